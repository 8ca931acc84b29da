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

The parts live where they belong: this module runs a prediction (inputs, world, capture space,
samples, the loop); :mod:`.predict_outputs` writes the poses; :mod:`mvgformer.viz.overlays`
draws the pictures; :mod:`mvgformer.viz.video` writes the MP4s.

While it runs, and after a failure, the run directory holds ``INCOMPLETE`` (with the error);
``poses.*`` and the MP4s appear only when every frame is done.
"""

from __future__ import annotations

import json
import logging
import time
import traceback
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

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
from ..viz.overlays import draw_overlays, write_frame_viz
from ..viz.video import Videos, VideoWriteError
from .checkpoint import CheckpointError, build_module, load_checkpoint
from .config_tools import plain
from .eval import postprocess_overrides, rig_centre, training_input_size, training_space
from .hydra_app import hydra_app, quiet_known_warnings
from .locations import output_dir
from .predict_outputs import write_poses
from .reporting import echo

log = logging.getLogger(__name__)

MARKER = "INCOMPLETE"
DEFAULT_SPACE_SIZE = (8000.0, 8000.0, 2000.0)
CONVENTION_BY_JOINTS = {15: "panoptic15", 19: "coco19", 14: "shelf14"}


class PredictError(ValueError):
    """A prediction run that cannot start (bad options); the message names the option."""


ERRORS = (FootageError, CalibrationError, CameraError, CheckpointError, PredictError, VideoWriteError)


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


@torch.no_grad()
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
