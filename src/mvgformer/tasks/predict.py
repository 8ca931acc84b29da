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
  ``joint_names``, ``convention``, ``cameras``, ``space_center`` / ``space_size`` /
  ``space_axes`` (the capture space in the calibration's world), ``aligned``,
  ``alignment_rotation`` / ``alignment_offset`` (with ``align=true``: ``X_aligned = R X +
  offset``, the world the network ran in; identity and zero otherwise);
- ``poses.json``: the same per frame, with the files each frame was read from, and the
  ``space`` and ``alignment`` (:meth:`~mvgformer.geometry.alignment.WorldAlignment.record`);
- in both, the frames that were skipped because a view could not be read (a corrupt or
  truncated image, a video frame that does not decode, an image of another size), each with the
  camera, file and reason (``on_bad_frame=error`` stops the run at such a frame instead);
- ``summary.json``: frames, persons, the skipped frames, seconds, the space and the alignment;
- ``frames.jsonl`` and ``predict_run.json`` (:mod:`.predict_resume`): the journal the poses are
  merged from, one line per frame appended (and fsynced) as the run goes, and what defines the run;
- with ``viz=true``: ``viz/<frame>_views.jpg`` (every view with the reprojected skeletons) and
  ``viz/<frame>_3d.png``; with ``video=true``: ``video/<camera>.mp4``.

Every output is in the calibration's own world, also with ``align=true`` (the network then runs
in the aligned world and everything goes back through the alignment).

The parts live where they belong: this module runs a prediction (inputs, world, capture space,
samples, the loop); :mod:`.predict_outputs` writes the poses; :mod:`mvgformer.viz.overlays`
draws the pictures; :mod:`mvgformer.viz.video` writes the MP4s.

While it runs, and after a failure, the run directory holds ``INCOMPLETE`` (with the error);
``poses.*`` and the MP4s appear only when every frame is done, but every frame done is in
``frames.jsonl``. The same command started again (after a kill or a failure) continues in that
run directory after the last frame written, each frame written once; a run directory of
another checkpoint, calibration, input or option is refused (see :mod:`.predict_resume`). With
``video=true`` a continued run draws the frames done before again from the journal.
"""

from __future__ import annotations

import json
import logging
import os
import time
import traceback
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
import torch
from omegaconf import DictConfig
from tqdm import tqdm

from ..data.collate import collate_samples
from ..data.footage import Footage, FootageError, UnreadableFrame, open_footage, parse_frames
from ..data.images import normalize_images, warp_image
from ..data.sample import assemble_sample
from ..geometry import Camera, CameraError, get_convention, select_cameras, stack_cameras
from ..geometry.affine import get_affine
from ..geometry.alignment import AmbiguousUpError, WorldAlignment, align_cameras, parse_up, tilt_warning
from ..geometry.calibration import CalibrationError, read_calibration
from ..viz.overlays import draw_overlays, write_frame_viz
from ..viz.video import Videos, VideoWriteError
from .checkpoint import CheckpointError, build_module, load_checkpoint
from .config_tools import plain
from .eval import network_overrides, postprocess_overrides, rig_centre, training_input_size, training_space
from .hydra_app import hydra_app, quiet_known_warnings
from .locations import output_dir
from .predict_outputs import output_world, skipped_views, write_poses
from .predict_resume import (
    MARKER,
    RUN_FILE,
    Journal,
    ResumeError,
    as_record,
    command_key,
    pose_line,
    run_definition,
    skipped_line,
    task_overrides,
)
from .reporting import echo

log = logging.getLogger(__name__)

RUNNING = "mvgformer-predict is running (or was stopped): the outputs here are not complete\n"
BAD_FRAME_POLICIES = ("skip", "error")
LOGGED_SKIPS = 20  # skipped frames logged one by one; all are in the outputs and the summary
DEFAULT_SPACE_SIZE = (8000.0, 8000.0, 2000.0)
CONVENTION_BY_JOINTS = {15: "panoptic15", 19: "coco19", 14: "shelf14"}


class PredictError(ValueError):
    """A prediction run that cannot start (bad options); the message names the option."""


ERRORS = (FootageError, CalibrationError, CameraError, CheckpointError, PredictError, VideoWriteError, ResumeError)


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
    given, with a warning naming the file when the world looks tilted by more than 30 deg.
    Cameras that do not determine up (one camera, parallel cameras, ...) need ``align_up``."""
    if not cfg.get("align", False):
        warning = tilt_warning(cameras, str(cfg.calibration))
        if warning:
            log.warning(warning)
        return cameras, None
    up = cfg.get("align_up")
    floor = cfg.get("align_floor")
    from_people = str(up) == "people"
    if from_people and floor is not None:
        raise PredictError("align_up=people finds the floor from the people too; leave align_floor=null")
    try:
        up = parse_up(str(up)) if up and not from_people else None
    except ValueError as exc:
        raise PredictError(f"align_up: {exc}") from None
    try:
        if from_people:
            from .floor import estimate_world

            world = estimate_world(
                predict,
                cameras,
                str(cfg.ckpt),
                str(cfg.input),
                None,
                str(cfg.get("align_frames") or "0:40:4"),
                where=str(cfg.calibration),
                refine_up=True,
            )
            log.info(
                "align_up=people: up %s (%s, %.2f deg from the cameras' estimate), floor %.1f mm, from %d ankles",
                np.round(world.up, 4).tolist(),
                "from the people" if world.up_from_people else "the cameras'",
                world.up_moved_deg,
                world.floor,
                world.ankles,
            )
            up, floor = world.up, world.floor
        aligned, alignment = align_cameras(
            cameras, up, None if floor is None else float(floor), str(cfg.calibration), "align_up"
        )
    except AmbiguousUpError as exc:
        raise PredictError(f"align=true: {exc}") from None
    log.info("align=true: %s", alignment.record())
    return aligned, alignment


def bad_frame_policy(cfg: DictConfig) -> str:
    """``on_bad_frame``: ``skip`` (record the frame's bad views and go on) or ``error``."""
    policy = str(cfg.get("on_bad_frame", "skip"))
    if policy not in BAD_FRAME_POLICIES:
        raise PredictError(f"on_bad_frame={policy}: use {' or '.join(BAD_FRAME_POLICIES)}")
    return policy


def open_journal(cfg: DictConfig, out: Path, footage: Footage, frames: Sequence[int]) -> Journal:
    """Start the run's journal in ``out``, or continue the one there if it is of this run."""
    from .packaged import resolve_checkpoint_path

    options = {str(k): plain(cfg.get(k)) for k in cfg.keys() if str(k) not in ("hydra", "paths")}
    defines = run_definition(
        options,
        resolve_checkpoint_path(str(cfg.ckpt)),
        Path(str(cfg.calibration)),
        Path(str(cfg.input)),
        footage,
        frames,
    )
    command = {"overrides": command_key(task_overrides(cfg)), "cwd": os.getcwd()}
    return Journal.open(out, command, defines)


def placeholder(images: Sequence[Optional[np.ndarray]], cameras: Sequence[Camera]) -> List[np.ndarray]:
    """The views of a skipped frame for the MP4s: those that were read, black for the others."""
    return [im if im is not None else np.zeros((c.height, c.width, 3), np.uint8) for im, c in zip(images, cameras)]


def redraw_videos(videos: Videos, footage: Footage, journal: Journal, cams, to_drawn, limbs, num_joints: int) -> None:
    """The MP4 frames of the frames an interrupted run did, drawn again from its journal
    (``to_drawn``: the journal's poses (P, J, 3) in the frame of ``cams``)."""
    log.info("video=true: drawing the %d frames done before again", len(journal.done))
    for line in journal.lines():
        images, bad = footage.read_views(int(line["frame"]))
        if "skipped" in line or bad:
            videos.write(placeholder(images, footage.cameras))
        else:
            videos.write(draw_overlays(images, to_drawn(as_record(line, num_joints)["poses"]), cams, limbs))


@torch.no_grad()
def predict(cfg: DictConfig, out: Path) -> Dict[str, Any]:
    """Run the prediction into ``out``, or continue the one there; returns a summary (frames,
    persons, skipped frames, seconds, files)."""
    quiet_known_warnings()
    marker = out / MARKER
    # a new run directory is this run's from the start; one that holds a run is written only
    # once its journal shows that run to be this one
    owned = not any((out / name).exists() for name in (RUN_FILE, "poses.npz", "summary.json"))
    if owned:
        marker.write_text(RUNNING)
    videos: Optional[Videos] = None
    journal: Optional[Journal] = None
    try:
        policy = bad_frame_policy(cfg)
        ckpt = load_checkpoint(str(cfg.ckpt))
        user_cameras, footage = load_inputs(cfg)
        cameras, alignment = world_of(user_cameras, cfg)  # every output goes back to user_cameras' frame
        frames = parse_frames(plain(cfg.get("frames")), footage.num_frames)
        space = resolve_space(plain(cfg.get("space")), cameras, ckpt)
        input_size = tuple(plain(cfg.get("input_size")) or training_input_size(ckpt) or ())
        if len(input_size) != 2:
            raise PredictError(
                "input_size: the checkpoint does not store its training input size; give input_size=[W,H]"
            )
        journal = open_journal(cfg, out, footage, frames)
        previous = journal.previous_summary()
        if previous is not None:
            log.info("%s holds this prediction, complete; nothing to do", out)
            return previous
        owned = True
        marker.write_text(RUNNING)
        todo = journal.todo(frames)
        if journal.continued_after:
            log.info(
                "continuing %s: %d of %d frames done, from frame %s",
                out,
                journal.continued_after,
                len(frames),
                todo[:1],
            )
        device = _device(str(cfg.get("device", "cpu")))
        module = build_module(
            ckpt,
            ["predict"],
            net=network_overrides(cfg, ckpt),
            postprocess=postprocess_overrides(cfg),
            where=str(cfg.ckpt),
        )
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
            if journal.done:
                to_drawn = (lambda p: p) if alignment is None else alignment.to_aligned
                redraw_videos(videos, footage, journal, cams, to_drawn, convention.limbs, num_joints)
        batch_size = max(1, int(cfg.get("batch_size", 1)))
        tic = time.perf_counter()
        bar = tqdm(
            total=len(frames),
            initial=len(frames) - len(todo),
            unit="frame",
            desc="predict",
            disable=not cfg.get("progress_bar", True),
        )
        stop: Optional[UnreadableFrame] = None  # on_bad_frame=error: the bad view to stop at
        predicted = 0
        for start in range(0, len(todo), batch_size):
            chunk = todo[start : start + batch_size]
            read = [footage.read_views(f) for f in chunk]  # per frame: V images (None: unreadable), problems
            first_bad = next((i for i, (_, bad) in enumerate(read) if bad), None)
            if policy == "error" and first_bad is not None:
                stop = read[first_bad][1][0]
                chunk, read = chunk[:first_bad], read[:first_bad]  # the frames before it are kept
            good = [i for i, (_, bad) in enumerate(read) if not bad]
            lines: Dict[int, Dict[str, Any]] = {}
            drawn_views: Dict[int, List[np.ndarray]] = {}
            if good:
                samples = [
                    make_sample(read[i][0], cams, affines, input_size, space, chunk[i], num_joints, {"frame": chunk[i]})
                    for i in good
                ]
                batch = {
                    k: (v.to(device) if isinstance(v, torch.Tensor) else v) for k, v in collate_samples(samples).items()
                }
                pred = module.predict_poses(batch)
                for b, i in enumerate(good):
                    f, views = chunk[i], read[i][0]
                    keep = pred["pred_valid"][b].cpu()
                    poses = pred["pred_poses"][b].cpu()[keep].double().numpy()  # (P, J, 3)
                    scores = pred["pred_scores"][b].cpu()[keep].double().numpy()  # (P,)
                    lines[i] = pose_line(
                        f,
                        footage.frame_ids[f],
                        footage.files(f),
                        poses if alignment is None else alignment.to_original(poses),  # the user's frame
                        scores,
                    )
                    if cfg.get("viz") or videos is not None:
                        drawn = draw_overlays(views, poses, cams, convention.limbs)
                        drawn_views[i] = drawn
                        if cfg.get("viz"):
                            user = poses if alignment is None else alignment.to_original(poses)
                            write_frame_viz(out / "viz", f, drawn, user_cameras, user, bool(cfg.get("viz_3d", True)))
            for i, (images, bad) in enumerate(read):
                if bad:
                    f = chunk[i]
                    lines[i] = skipped_line(f, footage.frame_ids[f], footage.files(f), [e.view.as_dict() for e in bad])
                    if journal.skipped + sum("skipped" in v for v in lines.values()) <= LOGGED_SKIPS:
                        log.warning("frame %d skipped: %s", f, "; ".join(e.view.message() for e in bad))
                if videos is not None:
                    videos.write(drawn_views[i] if i in drawn_views else placeholder(images, cameras))
            journal.append([lines[i] for i in range(len(chunk))])  # the frames' lines, in order, once done
            predicted += len(good)
            bar.update(len(chunk))
            if stop is not None:
                break
        bar.close()
        seconds = time.perf_counter() - tic
        if stop is not None:
            raise stop
        footage.close()
        records: List[Dict[str, Any]] = []
        skipped: List[Dict[str, Any]] = []
        for line in journal.lines():
            (skipped if "skipped" in line else records).append(as_record(line, num_joints))
        world = output_world(alignment, space)  # the capture space and the alignment, in the calibration's frame
        npz, js = write_poses(out, records, convention, cameras, space, str(cfg.ckpt), skipped=skipped, world=world)
        files = [str(npz), str(js)] + ([str(p) for p in videos.finish()] if videos is not None else [])
        videos = None
        persons = sum(len(r["scores"]) for r in records)
        summary = {
            "frames": len(records),
            "persons": persons,
            "frames_skipped": len(skipped),
            "skipped": skipped_views(skipped),
            "continued_after": journal.continued_after,  # frames an interrupted run had done
            "seconds": round(seconds, 2),
            "fps": round(predicted / seconds, 2) if seconds > 0 else None,
            "files": files + [str(journal.path)],
            "space": world["space"],
            "alignment": world["alignment"],
        }
        tmp = out / ".summary.json.partial"
        tmp.write_text(json.dumps(summary, indent=1))
        os.replace(tmp, out / "summary.json")
    except BaseException as exc:
        if videos is not None:
            videos.abort()
        if owned:
            kept = ""
            if journal is not None and journal.done:
                kept = (
                    f"The {len(journal.done)} frames done are kept in {journal.path}; the same command continues "
                    f"after them (with on_bad_frame=skip, frames that cannot be read are skipped and recorded).\n\n"
                )
            marker.write_text(
                f"mvgformer-predict failed; the outputs here are not complete.\n\n{kept}"
                f"{type(exc).__name__}: {exc}\n\n{traceback.format_exc()}"
            )
        raise
    finally:
        if journal is not None:
            journal.close()
    marker.unlink()
    return summary


def run(cfg: DictConfig) -> Dict[str, Any]:
    """The Hydra task; a bad input ends the run with its message (and exit status 1)."""
    out = output_dir(cfg)
    try:
        summary = predict(cfg, out)
    except ERRORS as exc:
        log.error("%s", exc)
        raise SystemExit(f"mvgformer-predict: {exc}") from None
    skipped = summary.get("frames_skipped", 0)
    note = f", {skipped} skipped (views that could not be read: {out / 'summary.json'})" if skipped else ""
    again = summary.get("continued_after", 0)
    note += f", continued after the {again} frames of an interrupted run" if again else ""
    echo(
        f"{summary['frames']} frames, {summary['persons']} persons, {summary['fps']} frames/s{note}; "
        f"poses: {out / 'poses.json'}, {out / 'poses.npz'}"
    )
    return summary


def main() -> None:
    """Console-script entry point (``mvgformer-predict``)."""
    hydra_app("predict", run)


if __name__ == "__main__":
    main()
