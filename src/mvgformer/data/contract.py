"""The batch contract in one place: the keys a sample and a batch hold, with their shapes.

docs/design.md ("The batch contract") explains each key and its units. The datasets build
samples through :func:`mvgformer.data.sample.assemble_sample`, :mod:`mvgformer.data.collate`
pads the person-indexed keys, and the model, the baseline and the pictures read the camera keys.
Shapes are per batch (a sample drops the leading B).
"""

from __future__ import annotations

from typing import Dict, Mapping, Tuple

#: the cameras of a batch, all in original-image pixels except ``affine`` (original -> network)
CAMERA_KEYS: Tuple[str, ...] = ("K", "R", "t", "dist", "image_size", "affine")

#: key -> shape of the inputs the network reads
INPUT_SHAPES: Mapping[str, str] = {
    "images": "(B, V, 3, H, W)",
    "K": "(B, V, 3, 3)",
    "R": "(B, V, 3, 3)",
    "t": "(B, V, 3)",
    "dist": "(B, V, 5)",
    "image_size": "(B, V, 2)",
    "affine": "(B, V, 3, 3)",
    "space_center": "(B, 3)",
    "space_size": "(B, 3)",
}

#: key -> shape of the ground truth
TARGET_SHAPES: Mapping[str, str] = {
    "poses_3d": "(B, P, J, 3)",
    "joints_vis": "(B, P, J)",
    "person_valid": "(B, P)",
    "poses_2d": "(B, V, P, J, 2)",
    "joints_2d_vis": "(B, V, P, J)",
}

#: optional ground truth (synthetic frames with ``occlusion_labels``): ``joints_2d_seen``
#: (B, V, P, J) bool, the joint is in the view *and* its pixel shows its own person (not another
#: person or the background; a joint behind its own body counts as seen)
OPTIONAL_TARGET_SHAPES: Mapping[str, str] = {"joints_2d_seen": "(B, V, P, J)"}

#: person-indexed keys and the dimension of P in a sample (collate pads it)
PERSON_DIM: Mapping[str, int] = {
    "poses_3d": 0,
    "joints_vis": 0,
    "person_valid": 0,
    "poses_2d": 1,
    "joints_2d_vis": 1,
    "joints_2d_seen": 1,
}

#: keys collated as lists instead of stacked
LIST_KEYS: Tuple[str, ...] = ("meta",)

#: the other keys: ``frame_index`` (B,) int64, dataset-unique; ``meta`` a list of B dicts
OTHER_SHAPES: Dict[str, str] = {"frame_index": "(B,)", "meta": "list of B dicts"}
