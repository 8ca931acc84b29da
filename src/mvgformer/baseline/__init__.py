"""The learning-free geometric baseline: the proposal pipeline's poses as detections."""

from .geometric import GeometricBaseline

__all__ = ["GeometricBaseline"]
