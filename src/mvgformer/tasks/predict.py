"""``mvgformer-predict``: 3D poses from synchronised footage of a calibrated rig.

A Hydra app on ``conf/predict.yaml``. The footage (:mod:`mvgformer.data.footage`) is matched
to the calibration's cameras and checked before anything is written; each frame then goes
through the same path as a dataset sample (`~mvgformer.data.images.load_views`'s
warp and normalisation, :func:`~mvgformer.data.sample.assemble_sample` with no ground
truth) and the checkpoint's model at its training input size, as in ``mvgformer-eval``.

Outputs in the run directory:

- ``poses.npz``: ``poses`` (F, P, J, 4) float32 (x, y, z in world mm of the calibration, and
  the detection's score, the same for every joint of a person), ``valid`` (F, P) bool,
  ``frame`` (F,) rig frame indices, ``frame_id`` (F,) the first camera's frame numbers,
  ``joint_names``, ``convention``, ``cameras``, ``space_center`` / ``space_size``;
- ``poses.json``: the same per frame, with the files each frame was read from;
- with ``viz=true``: ``viz/<frame>_views.jpg`` (every view with the reprojected skeletons) and
  ``viz/<frame>_3d.png``; with ``video=true``: ``video/<camera>.mp4``.

While it runs, and after a failure, the run directory holds ``INCOMPLETE`` (with the error);
``poses.*`` and the MP4s appear only when every frame is done.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
import traceback
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import cv2
import numpy as np
import torch
from omegaconf import DictConfig
from tqdm import tqdm

from ..data.collate import collate_samples
from ..data.footage import Footage, FootageError, open_footage, parse_frames
from ..data.images import normalize_images, warp_image
from ..data.sample import assemble_sample
from ..geometry import Camera, CameraError, get_convention, select_cameras, stack_cameras
from ..geometry.affine import get_affine
from ..geometry.alignment import WorldAlignment, align_cameras, parse_up, tilt_warning
from ..geometry.calibration import CalibrationError, read_calibration
from .checkpoint import CheckpointError, build_module, load_checkpoint
from .config_tools import plain
from .eval import postprocess_overrides, rig_centre, training_input_size, training_space
from .hydra_app import hydra_app, quiet_known_warnings
from .locations import output_dir
from .reporting import echo

log = logging.getLogger(__name__)

MARKER = "INCOMPLETE"
DEFAULT_SPACE_SIZE = (8000.0, 8000.0, 2000.0)
CONVENTION_BY_JOINTS = {15: "panoptic15", 19: "coco19", 14: "shelf14"}


class PredictError(ValueError):
    """A prediction run that cannot start (bad options); the message names the option."""


ERRORS = (FootageError, CalibrationError, CameraError, CheckpointError, PredictError)


def default_space(cameras: Sequence[Camera], ckpt: Mapping[str, Any]) -> Tuple[Tuple[float, ...], Tuple[float, ...]]:
    """The capture space of ``space=auto``: the rig's own, from its calibration (the rule of a
    user rig's suite set, ``mvgformer.data.synthetic.footprint_space``): the floor cells that its
    cameras see well, grown by 300 mm, 2 m high, centred 800 mm above the floor (z up, floor at
    z = 0). A rig whose cameras see no common floor falls back to ``space=training``."""
    from ..data.synthetic import footprint_space

    try:
        space = footprint_space(cameras)
    except ValueError as err:
        log.warning("space=auto: %s; using space=training instead", err)
        return training_default_space(cameras, ckpt)
    return tuple(space.center), tuple(space.size)


def training_default_space(
    cameras: Sequence[Camera], ckpt: Mapping[str, Any]
) -> Tuple[Tuple[float, ...], Tuple[float, ...]]:
    """The capture space of ``space=training``: the checkpoint's training-space size (its query
    grid spacing), centred in x, y on the point closest to all optical axes, at the training
    space's height; 8 x 8 x 2 m at z = 1 m without one."""
    _, space = training_space(ckpt)
    size = tuple(float(v) for v in space["size"]) if space else DEFAULT_SPACE_SIZE
    return tuple(rig_centre(cameras, space)), size


def resolve_space(
    spec: Any, cameras: Sequence[Camera], ckpt: Mapping[str, Any]
) -> Tuple[Tuple[float, ...], Tuple[float, ...]]:
    if spec in (None, "auto"):
        return default_space(cameras, ckpt)
    if spec == "training":
        return training_default_space(cameras, ckpt)
    if isinstance(spec, Mapping) and "center" in spec and "size" in spec:
        center, size = tuple(float(v) for v in spec["center"]), tuple(float(v) for v in spec["size"])
        if len(center) == 3 and len(size) == 3 and all(s > 0 for s in size):
            return center, size
    raise PredictError(f"space={spec!r}: expected auto, training or {{center: [x, y, z], size: [sx, sy, sz]}} in mm")


def joint_convention(num_joints: int):
    if num_joints not in CONVENTION_BY_JOINTS:
        raise PredictError(f"the checkpoint's model predicts {num_joints} joints; no joint convention has that many")
    return get_convention(CONVENTION_BY_JOINTS[num_joints])


def make_sample(
    images: Sequence[np.ndarray],
    cams: Mapping[str, torch.Tensor],
    affines: np.ndarray,
    input_size: Tuple[int, int],
    space,
    frame: int,
    num_joints: int,
    meta: dict,
) -> dict:
    """One frame in the data contract with no ground truth (0 persons)."""
    warped = np.stack([warp_image(im, affines[v], input_size) for v, im in enumerate(images)])  # (V, H, W, 3)
    return assemble_sample(
        normalize_images(warped),
        cams,
        affines,
        torch.zeros(0, num_joints, 3),
        torch.zeros(0, num_joints, dtype=torch.bool),
        torch.zeros(0, dtype=torch.bool),
        space,
        frame,
        meta,
    )


# ----------------------------------------------------------------------------- drawing
def draw_overlays(
    images: Sequence[np.ndarray], poses: np.ndarray, cams: Mapping[str, torch.Tensor], limbs
) -> List[np.ndarray]:
    """Each original view (H, W, 3) RGB with the (P, J, 3) poses reprojected, as new images."""
    from ..viz.views import PRED_COLORS, draw_poses_2d, project_to_view

    out = [im.copy() for im in images]
    if len(poses) == 0:
        return out
    eye = torch.eye(3, dtype=torch.float64).expand(len(images), 3, 3)
    uv, front = project_to_view(
        torch.as_tensor(poses, dtype=torch.float64), cams["K"], cams["R"], cams["t"], cams["dist"], eye
    )  # (V, P, J, 2), (V, P, J)
    for v, image in enumerate(out):
        scale = max(1, round(max(image.shape[:2]) / 500))
        for p in range(len(poses)):
            draw_poses_2d(
                image,
                uv[v, p : p + 1].numpy(),
                front[v, p : p + 1].numpy(),
                PRED_COLORS[p % len(PRED_COLORS)],
                limbs,
                thickness=scale,
                radius=scale + 1,
            )
    return out


def tile(images: Sequence[np.ndarray], names: Sequence[str], width: int = 480) -> np.ndarray:
    """The views in a grid of up to 3 columns, each resized to ``width`` pixels, named."""
    cols = min(3, len(images))
    rows = math.ceil(len(images) / cols)
    resized = [cv2.resize(im, (width, max(1, round(im.shape[0] * width / im.shape[1])))) for im in images]
    h = max(r.shape[0] for r in resized)
    canvas = np.zeros((rows * h, cols * width, 3), np.uint8)
    for i, (im, name) in enumerate(zip(resized, names)):
        y, x = (i // cols) * h, (i % cols) * width
        canvas[y : y + im.shape[0], x : x + width] = im
        cv2.putText(canvas, name, (x + 6, y + 18), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1, cv2.LINE_AA)
    return canvas


class Videos:
    """One MP4 writer per camera, written under temporary names and renamed by :meth:`finish`."""

    def __init__(self, folder: Path, cameras: Sequence[Camera], fps: float) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        self.final = [folder / f"{c.name}.mp4" for c in cameras]
        self.tmp = [folder / f".{c.name}.partial.mp4" for c in cameras]
        fourcc = cv2.VideoWriter_fourcc(*"mp4v")
        self.writers = [cv2.VideoWriter(str(t), fourcc, float(fps), c.image_size) for t, c in zip(self.tmp, cameras)]
        for w, t in zip(self.writers, self.tmp):
            if not w.isOpened():
                raise PredictError(f"cannot write the video {t} (no MP4 encoder in this OpenCV build?)")

    def write(self, images: Sequence[np.ndarray]) -> None:
        for w, im in zip(self.writers, images):
            w.write(cv2.cvtColor(im, cv2.COLOR_RGB2BGR))

    def finish(self) -> List[Path]:
        for w in self.writers:
            w.release()
        for t, f in zip(self.tmp, self.final):
            os.replace(t, f)
        return self.final

    def abort(self) -> None:
        for w in self.writers:
            w.release()


# ----------------------------------------------------------------------------- outputs
def _atomic_write(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.partial{path.suffix}")
    write(tmp)
    os.replace(tmp, path)


def write_poses(
    out: Path, records: List[Dict[str, Any]], convention, cameras: Sequence[Camera], space, ckpt_path: str
) -> Tuple[Path, Path]:
    """``poses.npz`` and ``poses.json`` from per-frame records (``frame``, ``frame_id``,
    ``files``, ``poses`` (P, J, 3), ``scores`` (P,))."""
    F, J = len(records), len(convention.joints)
    P = max([1] + [len(r["scores"]) for r in records])
    poses = np.zeros((F, P, J, 4), np.float32)
    valid = np.zeros((F, P), bool)
    for i, r in enumerate(records):
        n = len(r["scores"])
        poses[i, :n, :, :3] = r["poses"]
        poses[i, :n, :, 3] = np.asarray(r["scores"])[:, None]
        valid[i, :n] = True
    arrays = {
        "poses": poses,
        "valid": valid,
        "frame": np.array([r["frame"] for r in records], np.int64),
        "frame_id": np.array([r["frame_id"] for r in records], np.int64),
        "joint_names": np.array(convention.joints),
        "convention": np.array(convention.name),
        "cameras": np.array([c.name for c in cameras]),
        "units": np.array("mm"),
        "space_center": np.array(space[0]),
        "space_size": np.array(space[1]),
    }
    npz, js = out / "poses.npz", out / "poses.json"
    _atomic_write(npz, lambda p: np.savez_compressed(open(p, "wb"), **arrays))
    document = {
        "convention": convention.name,
        "joint_names": list(convention.joints),
        "units": "mm",
        "layout": "per person: joints x [x, y, z, score]; score = the detection's score, the same for every joint",
        "checkpoint": str(ckpt_path),
        "cameras": [c.name for c in cameras],
        "space": {"center": list(space[0]), "size": list(space[1])},
        "frames": [
            {
                "frame": r["frame"],
                "frame_id": r["frame_id"],
                "files": r["files"],
                "persons": [
                    {
                        "score": float(s),
                        "joints": np.concatenate([np.asarray(p, np.float64), np.full((J, 1), float(s))], 1)
                        .round(3)
                        .tolist(),
                    }
                    for p, s in zip(r["poses"], r["scores"])
                ],
            }
            for r in records
        ],
    }
    _atomic_write(js, lambda p: p.write_text(json.dumps(document, indent=1)))
    return npz, js


# ----------------------------------------------------------------------------- the run
def _device(name: str) -> torch.device:
    try:
        device = torch.device(str(name))
    except RuntimeError as exc:
        raise PredictError(f"device={name}: {exc}") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise PredictError(f"device={name}: CUDA is not available on this machine")
    return device


def load_inputs(cfg: DictConfig) -> Tuple[List[Camera], Footage]:
    """The calibration's cameras (subset as asked) and the matched footage, checked."""
    size = plain(cfg.get("image_size"))
    all_cams = read_calibration(
        str(cfg.calibration),
        str(cfg.get("calibration_format") or "auto"),
        tuple(size) if size else None,
        cfg.get("calibration_units"),
    )
    names = plain(cfg.get("use_cameras"))
    cameras = select_cameras(all_cams, list(names), where=str(cfg.calibration)) if names else list(all_cams)
    footage = open_footage(
        str(cfg.input),
        cameras,
        str(cfg.get("match", "auto")),
        plain(cfg.get("offsets")) or {},
        bool(cfg.get("trim", False)),
        [c.name for c in all_cams],
        mixed_fps=bool(cfg.get("mixed_fps", False)),
    )
    return cameras, footage


@torch.no_grad()
def world_of(cameras: List[Camera], cfg: DictConfig) -> Tuple[List[Camera], Optional[WorldAlignment]]:
    """The cameras the network sees: with ``align=true`` in a z-up world with the floor at z = 0
    (poses go back to the calibration's frame through the returned alignment); otherwise as
    given, with a warning naming the file when the world looks tilted by more than 30 deg."""
    if not cfg.get("align", False):
        warning = tilt_warning(cameras, str(cfg.calibration))
        if warning:
            log.warning(warning)
        return cameras, None
    up = cfg.get("align_up")
    try:
        up = parse_up(str(up)) if up else None
    except ValueError as exc:
        raise PredictError(f"align_up: {exc}") from None
    floor = cfg.get("align_floor")
    aligned, alignment = align_cameras(cameras, up, None if floor is None else float(floor))
    log.info("align=true: the world turned by %s, shifted by %s mm", np.round(alignment.Q, 3).tolist(), alignment.d)
    return aligned, alignment


def predict(cfg: DictConfig, out: Path) -> Dict[str, Any]:
    """Run the prediction into ``out``; returns a summary (frames, persons, seconds, files)."""
    quiet_known_warnings()
    marker = out / MARKER
    marker.write_text("mvgformer-predict is running (or was stopped): the outputs here are not complete\n")
    videos: Optional[Videos] = None
    try:
        ckpt = load_checkpoint(str(cfg.ckpt))
        cameras, footage = load_inputs(cfg)
        cameras, alignment = world_of(cameras, cfg)
        frames = parse_frames(plain(cfg.get("frames")), footage.num_frames)
        space = resolve_space(plain(cfg.get("space")), cameras, ckpt)
        input_size = tuple(plain(cfg.get("input_size")) or training_input_size(ckpt) or ())
        if len(input_size) != 2:
            raise PredictError(
                "input_size: the checkpoint does not store its training input size; give input_size=[W,H]"
            )
        device = _device(str(cfg.get("device", "cpu")))
        module = build_module(ckpt, ["predict"], postprocess=postprocess_overrides(cfg), where=str(cfg.ckpt))
        module = module.to(device).eval()
        num_joints = int(ckpt["hyper_parameters"]["net"].get("num_joints", 15))
        convention = joint_convention(num_joints)
        cams = stack_cameras(cameras, torch.float64)
        affines = np.stack([get_affine(c.image_size, input_size) for c in cameras])  # (V, 3, 3)
        log.info(
            "%d cameras, %d of %d frames, input %dx%d, space centre %s size %s mm",
            len(cameras),
            len(frames),
            footage.num_frames,
            input_size[0],
            input_size[1],
            space[0],
            space[1],
        )
        if cfg.get("video"):
            videos = Videos(out / "video", cameras, float(cfg.get("fps") or footage.fps or 25.0))
        records: List[Dict[str, Any]] = []
        batch_size = max(1, int(cfg.get("batch_size", 1)))
        tic = time.perf_counter()
        bar = tqdm(total=len(frames), unit="frame", desc="predict", disable=not cfg.get("progress_bar", True))
        for start in range(0, len(frames), batch_size):
            chunk = frames[start : start + batch_size]
            views = [footage.read(f) for f in chunk]
            samples = [
                make_sample(v, cams, affines, input_size, space, f, num_joints, {"frame": f})
                for v, f in zip(views, chunk)
            ]
            batch = {
                k: (v.to(device) if isinstance(v, torch.Tensor) else v) for k, v in collate_samples(samples).items()
            }
            pred = module.predict_poses(batch)
            for b, f in enumerate(chunk):
                keep = pred["pred_valid"][b].cpu()
                poses = pred["pred_poses"][b].cpu()[keep].double().numpy()  # (P, J, 3)
                scores = pred["pred_scores"][b].cpu()[keep].double().numpy()  # (P,)
                records.append(
                    {
                        "frame": f,
                        "frame_id": footage.frame_ids[f],
                        "files": footage.files(f),
                        "poses": poses if alignment is None else alignment.to_original(poses),  # the user's frame
                        "scores": scores,
                    }
                )
                if cfg.get("viz") or videos is not None:
                    drawn = draw_overlays(views[b], poses, cams, convention.limbs)
                    if videos is not None:
                        videos.write(drawn)
                    if cfg.get("viz"):
                        write_frame_viz(out / "viz", f, drawn, cameras, poses, bool(cfg.get("viz_3d", True)))
            bar.update(len(chunk))
        bar.close()
        seconds = time.perf_counter() - tic
        footage.close()
        npz, js = write_poses(out, records, convention, cameras, space, str(cfg.ckpt))
        files = [str(npz), str(js)] + ([str(p) for p in videos.finish()] if videos is not None else [])
        videos = None
    except BaseException as exc:
        if videos is not None:
            videos.abort()
        marker.write_text(
            f"mvgformer-predict failed; the outputs here are not complete.\n\n"
            f"{type(exc).__name__}: {exc}\n\n{traceback.format_exc()}"
        )
        raise
    marker.unlink()
    persons = sum(len(r["scores"]) for r in records)
    summary = {
        "frames": len(records),
        "persons": persons,
        "seconds": round(seconds, 2),
        "fps": round(len(records) / seconds, 2) if seconds > 0 else None,
        "files": files,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def write_frame_viz(
    folder: Path, frame: int, drawn: Sequence[np.ndarray], cameras: Sequence[Camera], poses: np.ndarray, with_3d: bool
) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    grid = tile(drawn, [c.name for c in cameras])
    cv2.imwrite(str(folder / f"{frame:06d}_views.jpg"), cv2.cvtColor(grid, cv2.COLOR_RGB2BGR))
    if with_3d:
        from ..viz.skeleton3d import plot_skeletons_3d

        centres = np.stack([c.position for c in cameras])
        plot_skeletons_3d(
            pred=poses,
            cameras=centres,
            title=f"frame {frame}: {len(poses)} persons",
            path=folder / f"{frame:06d}_3d.png",
        )


def run(cfg: DictConfig) -> Dict[str, Any]:
    """The Hydra task; a bad input ends the run with its message (and exit status 1)."""
    out = output_dir(cfg)
    try:
        summary = predict(cfg, out)
    except ERRORS as exc:
        log.error("%s", exc)
        raise SystemExit(f"mvgformer-predict: {exc}") from None
    echo(
        f"{summary['frames']} frames, {summary['persons']} persons, {summary['fps']} frames/s; "
        f"poses: {out / 'poses.json'}, {out / 'poses.npz'}"
    )
    return summary


def main() -> None:
    """Console-script entry point (``mvgformer-predict``)."""
    hydra_app("predict", run)


if __name__ == "__main__":
    main()
