"""SRefiner gRPC inference service (torch-free: grpcio, onnxruntime, numpy, prometheus-client)."""

__version__ = "0.1.0"
