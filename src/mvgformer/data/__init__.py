"""Data: the synthetic engine, the Panoptic / Shelf / Campus readers, camera arrangements,
images, sample assembly, collate and the LightningDataModule shared by all data sources."""

from ..geometry.affine import affine_points, content_box, get_affine, transform_camera
from .arrangements import Arrangement, ArrangementError, available_arrangements, load_arrangement
from .augment import Augmentation
from .collate import PadCollate, collate_samples
from .datamodule import MultiViewDataModule, build_dataset
from .images import IMAGENET_MEAN, IMAGENET_STD, load_views, normalize_images, read_image, warp_image
from .index_cache import DatasetError, IndexCache
from .panoptic import TRAIN_SEQUENCES, VALIDATION_SEQUENCES, PanopticDataset
from .sample import assemble_sample, project_ground_truth
from .shelf_campus import FRAME_RANGES, CampusDataset, ShelfCampusDataset, ShelfDataset
from .synthetic import (
    AnyRigDataset,
    RenderConfig,
    SceneConfig,
    SyntheticMultiViewDataset,
    ViewpointMixDataset,
    export_dataset,
)

__all__ = [
    "AnyRigDataset",
    "Arrangement",
    "ArrangementError",
    "Augmentation",
    "CampusDataset",
    "DatasetError",
    "FRAME_RANGES",
    "IMAGENET_MEAN",
    "IMAGENET_STD",
    "IndexCache",
    "MultiViewDataModule",
    "PadCollate",
    "PanopticDataset",
    "RenderConfig",
    "SceneConfig",
    "ShelfCampusDataset",
    "ShelfDataset",
    "SyntheticMultiViewDataset",
    "ViewpointMixDataset",
    "TRAIN_SEQUENCES",
    "VALIDATION_SEQUENCES",
    "affine_points",
    "available_arrangements",
    "build_dataset",
    "collate_samples",
    "content_box",
    "export_dataset",
    "get_affine",
    "load_arrangement",
    "load_views",
    "normalize_images",
    "assemble_sample",
    "project_ground_truth",
    "read_image",
    "transform_camera",
    "warp_image",
]
