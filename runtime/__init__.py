"""The planner and the real-time loop. Imports numpy, numba, onnxruntime and pyserial only."""
