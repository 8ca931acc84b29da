"""Synthetic multi-view multi-person data: procedural people, real rigs, OpenCV renderer, export."""

from .anyrig import AnyRigDataset, sample_anyrig
from .dataset import SyntheticMultiViewDataset
from .export import LAYOUTS, export_dataset
from .renderer import RenderConfig, Renderer
from .scene import (
    Appearance,
    Person,
    PlacementArea,
    Scene,
    SceneConfig,
    footprint_space,
    people_space,
    placement_area,
    resolve_rig,
    sample_scene,
)
from .skeleton import FACE_JOINTS, POINT_NAMES, POSTURES, Body, sample_body
from .viewpoints import ViewpointMixDataset, virtual_rig

__all__ = [
    "AnyRigDataset",
    "Appearance",
    "Body",
    "FACE_JOINTS",
    "LAYOUTS",
    "POINT_NAMES",
    "POSTURES",
    "Person",
    "PlacementArea",
    "RenderConfig",
    "Renderer",
    "Scene",
    "SceneConfig",
    "SyntheticMultiViewDataset",
    "ViewpointMixDataset",
    "export_dataset",
    "footprint_space",
    "people_space",
    "placement_area",
    "resolve_rig",
    "sample_anyrig",
    "sample_body",
    "sample_scene",
    "virtual_rig",
]
