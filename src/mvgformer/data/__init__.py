"""Data: the synthetic engine and the image transforms shared by all data sources."""
from .synthetic import RenderConfig, SceneConfig, SyntheticMultiViewDataset, export_dataset
from .transforms import (
    IMAGENET_MEAN, IMAGENET_STD, affine_points, content_box, get_affine, normalize_images, transform_camera,
    warp_image,
)

__all__ = [
    "IMAGENET_MEAN", "IMAGENET_STD", "RenderConfig", "SceneConfig", "SyntheticMultiViewDataset", "affine_points",
    "content_box", "export_dataset", "get_affine", "normalize_images", "transform_camera", "warp_image",
]
