"""Policy export to ONNX, parity against torch, onnxruntime inference."""
