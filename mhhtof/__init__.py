"""mhhtof: momentum-constrained hybrid heuristic trajectory optimisation for assistive navigation.

The installed namespace maps the repository's folders:

- ``mhhtof.runtime``     (``runtime/``)     the planner and the real-time loop; numpy, numba, onnxruntime only
- ``mhhtof.firmware_io`` (``firmware_io/``) the serial guidance protocol, link, device simulator, C decoder
- ``mhhtof.trainer``     (``trainer/``)     CommonRoad scenarios, the gymnasium environment, RL training
- ``mhhtof.export``      (``export/``)      policy export to ONNX and its parity check
- ``mhhtof.benchmarks``  (``benchmarks/``)  latency and side-by-side speed measurements

Dependencies point one way: trainer -> runtime -> firmware_io; export -> trainer, runtime.
"""

__version__ = "0.1.0"
