"""A map-style dataset of synthetic multi-view frames, rendered on the fly for any rig.

``dataset[i]`` is frame ``i`` of the dataset ``seed``: the scene comes from
``default_rng([seed, i])`` (:mod:`.scene`), the images are drawn straight at the network input
size with the cameras ``K' = A K`` (:mod:`mvgformer.geometry.affine`), so they look as if rendered at full
resolution and then warped, exactly like real images. The sample follows the data contract of
``docs/design.md`` (all geometry in original-image pixels, 2D ground truth in network pixels), plus
``space_center`` / ``space_size`` (3,) (the capture space its people move in, mm) and ``frame_index`` () (the
index ``i``, a dataset-unique frame id).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import torch
from torch.utils.data import Dataset

from ...geometry import PANOPTIC15, Camera, CameraError, CaptureSpace, Rig, stack_cameras
from ...geometry.affine import content_box, get_affine, transform_camera
from ..images import normalize_images
from ..sample import assemble_sample, project_ground_truth
from .occlusion import joints_seen
from .renderer import RenderConfig, Renderer
from .scene import Scene, SceneConfig, people_space, placement_area, resolve_rig, sample_scene

NUM_JOINTS = PANOPTIC15.num_joints


def check_frame_index(index: int, num_frames: int) -> int:
    """``index`` as an int, or an IndexError when it is outside ``[0, num_frames)``."""
    index = int(index)
    if not 0 <= index < num_frames:
        raise IndexError(f"frame {index} out of range [0, {num_frames})")
    return index


class SyntheticMultiViewDataset(Dataset):
    """Synthetic frames of people seen by a camera rig.

    Args:
        rig: a packaged rig name (``panoptic``, ``shelf``, ``campus``), a calibration file, or a Rig.
        cameras: names of the cameras to render, in order, or an arrangement name ("CMU0") or YAML
            file; None for all.
        arrangement: name of the arrangement, for ``meta`` (default: ``"all"`` or ``"custom"``).
        num_frames: dataset length. seed: dataset seed.
        input_size: network input (width, height) the images are rendered at.
        scene: :class:`SceneConfig` or a mapping of its fields. render: :class:`RenderConfig` or mapping.
        rig_image_size: (width, height) for a Shelf / Campus format calibration file.
        space: capture space override (CaptureSpace or mapping with ``center`` and ``size``):
            where people may be placed for a rig without a packaged area, and the sample's
            ``space_center`` / ``space_size``. Without it a sample carries the space its people
            move in (:func:`~.scene.people_space` of the placement area).
        name: the ``dataset`` entry of ``meta``. sequence: the ``sequence`` entry (default
            ``synthetic_<rig>_s<seed>``).
        occlusion_labels: also render the label maps and add ``joints_2d_seen`` (V, P, J) bool
            to each sample: the joint is in the view on its own person's pixels
            (:func:`~.occlusion.joints_seen`), what ``model.loss.weights.loss_view`` trains on.
    """

    def __init__(
        self,
        rig: Union[str, Path, Rig] = "panoptic",
        cameras: Optional[Sequence[str]] = None,
        arrangement: Optional[str] = None,
        num_frames: int = 1000,
        seed: int = 0,
        input_size: Tuple[int, int] = (320, 192),
        scene: Optional[Union[SceneConfig, Mapping]] = None,
        render: Optional[Union[RenderConfig, Mapping]] = None,
        rig_image_size: Optional[Tuple[int, int]] = None,
        space: Optional[Union[CaptureSpace, Mapping]] = None,
        name: str = "synthetic",
        sequence: Optional[str] = None,
        occlusion_labels: bool = False,
    ) -> None:
        if int(num_frames) < 1:
            raise ValueError(f"synthetic dataset: num_frames must be >= 1, got {num_frames}")
        self.rig = resolve_rig(rig, rig_image_size, space)
        if isinstance(cameras, (str, os.PathLike)):  # an arrangement name or YAML file ("CMU0")
            from ..arrangements import load_arrangement

            named = load_arrangement(cameras)
            cameras, arrangement = list(named.cameras), arrangement or named.name
        names = list(cameras) if cameras is not None else self.rig.camera_names
        if not names:
            raise CameraError(f"rig '{self.rig.name}': the arrangement names no camera")
        if len(set(names)) != len(names):
            raise CameraError(f"rig '{self.rig.name}': the arrangement repeats a camera: {names}")
        self.cameras: List[Camera] = self.rig.select(names)
        self.arrangement = arrangement or ("all" if cameras is None else "custom")
        self.num_frames = int(num_frames)
        self.seed = int(seed)
        self.input_size = (int(input_size[0]), int(input_size[1]))
        self.scene_config = scene if isinstance(scene, SceneConfig) else SceneConfig.from_dict(scene)
        self.render_config = render if isinstance(render, RenderConfig) else RenderConfig.from_dict(render)
        self.name = name
        self.occlusion_labels = bool(occlusion_labels)
        self.sequence = sequence or f"synthetic_{self.rig.name}_s{self.seed}"
        self.affines = np.stack([get_affine(c.image_size, self.input_size) for c in self.cameras])  # (V, 3, 3)
        self.render_cameras = [transform_camera(c, a, self.input_size) for c, a in zip(self.cameras, self.affines)]
        self._tensors = stack_cameras(self.cameras, torch.float64)
        self.area = placement_area(self.rig, self.scene_config)  # fails early on a bad configuration
        self.space = self.rig.space if space is not None else people_space(self.area.bounds, self.scene_config.floor_z)
        self._renderer: Optional[Renderer] = None

    @property
    def renderer(self) -> Renderer:
        """The renderer (built on first use, so each DataLoader worker builds its own)."""
        if self._renderer is None:
            boxes = [content_box(c.image_size, self.input_size) for c in self.cameras]
            self._renderer = Renderer(
                self.render_cameras,
                self.seed,
                self.rig.space.center[:2],
                self.scene_config.floor_z,
                self.render_config,
                boxes,
                room_cameras=self.rig.cameras,
            )
        return self._renderer

    @property
    def camera_names(self) -> List[str]:
        return [c.name for c in self.cameras]

    def __len__(self) -> int:
        return self.num_frames

    def _check_index(self, index: int) -> int:
        return check_frame_index(index, self.num_frames)

    def scene(self, index: int) -> Scene:
        """The persons of frame ``index`` (no rendering)."""
        return sample_scene(self.seed, self._check_index(index), self.rig, self.scene_config, self.area)

    def render(self, index: int, labels: bool = False) -> Tuple[np.ndarray, Optional[np.ndarray], Scene]:
        """Un-normalised images of frame ``index``.

        Returns:
            images (V, H, W, 3) uint8 RGB at ``input_size``; label maps (V, H, W) uint8 or
            None (0 background, p + 1 for person p); the scene.
        """
        scene = self.scene(index)
        images, label_maps = self.renderer.render(scene, labels=labels)
        return images, label_maps, scene

    def ground_truth(self, scene: Scene) -> Dict[str, torch.Tensor]:
        """3D and 2D ground truth of a scene, padded to ``max_people`` persons.

        Returns:
            poses_3d (P, J, 3) mm; joints_vis (P, J); person_valid (P,); poses_2d (V, P, J, 2)
            network pixels; joints_2d_vis (V, P, J): in front of the camera, inside the
            original image and annotated.
        """
        poses, vis, valid = self._persons(scene)
        poses_2d, joints_2d_vis = project_ground_truth(poses, vis, self._tensors, self.affines)
        return {
            "poses_3d": poses.float(),
            "joints_vis": vis,
            "person_valid": valid,
            "poses_2d": poses_2d * valid[None, :, None, None],
            "joints_2d_vis": joints_2d_vis,
        }

    def _persons(self, scene: Scene) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """poses (P, J, 3) float64 mm, vis (P, J), valid (P,) of a scene, padded to max_people."""
        max_p, n = self.scene_config.max_people, scene.num_persons
        poses = np.zeros((max_p, NUM_JOINTS, 3))
        vis = np.zeros((max_p, NUM_JOINTS), bool)
        poses[:n], vis[:n] = scene.joints(), scene.joints_vis()
        return torch.from_numpy(poses), torch.from_numpy(vis), torch.arange(max_p) < n

    def __getitem__(self, index: int) -> dict:
        images, label_maps, scene = self.render(index, labels=self.occlusion_labels)
        poses, vis, valid = self._persons(scene)
        meta = {
            "dataset": self.name,
            "sequence": self.sequence,
            "frame": int(index),
            "rig": self.rig.name,
            "camera_names": self.camera_names,
            "arrangement": self.arrangement,
            "num_persons": scene.num_persons,
        }
        space = (self.space.center, self.space.size)
        sample = assemble_sample(
            normalize_images(images), self._tensors, self.affines, poses, vis, valid, space, int(index), meta
        )
        if label_maps is not None:
            sample["joints_2d_seen"] = joints_seen(label_maps, sample["poses_2d"], sample["joints_2d_vis"])
        return sample
