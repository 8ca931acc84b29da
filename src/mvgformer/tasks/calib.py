"""``mvgformer-calib``: convert calibration files between formats and show what they hold.

::

    mvgformer-calib show in=calibration.toml
    mvgformer-calib convert in=calibration_160422_ultimatum1.json out=calib/intri.yml
    mvgformer-calib convert in=intri.yml out=rig.toml cameras=1,3,5 rename=left,mid,right
    mvgformer-calib convert in=cams/ out=rig.json format=panoptic units=m
    mvgformer-calib align in=calibration.toml out=aligned.toml [up=-y] [floor=-1250 | floor=floor.txt]

Arguments are ``key=value``:

- ``in``: the calibration file (a folder for EasyMocap / XRPrimer);
- ``out``: convert: the file or folder to write;
- ``format``: convert: the output format (default from ``out``'s name: ``.toml`` anipose,
  ``intri.yml`` EasyMocap, other ``.yml`` OpenCV);
- ``in_format``: the input format (default: detected);
- ``units`` / ``out_units``: the input's / output's length unit where the format leaves it open
  (mm, cm, m);
- ``image_size``: ``WIDTHxHEIGHT`` for inputs that do not store it (Shelf / Campus, EasyMocap
  without H_/W_);
- ``cameras``: a comma-separated subset of camera names, in the order to keep;
- ``rename``: new names for the kept cameras, comma-separated, same count;
- ``up``: align: the world's up axis (``+x``, ``-y``, ...; default: estimated from the cameras,
  which are taken to be mounted upright with little roll, looking level or down; when they do
  not determine it, ``align`` refuses and asks for ``up=``), or ``people``: the cameras' estimate
  refined by the people a checkpoint finds in the footage (the plane their ankles stand on and
  their torsos; needs ``ckpt=`` and ``input=`` and finds the floor with them, ``floor=auto``);
- ``floor``: align: the floor's height along up in the input's world (mm), a text / ``.npy``
  file of 3D floor points (x y z per row, mm), or ``auto``: one ankle height below the ankles of
  the people a checkpoint (``ckpt=``, e.g. ``packaged``) finds in the footage ``input=`` (frames
  ``frames=``, default ``0:40:4``; :mod:`mvgformer.tasks.floor`); default: the input's origin is
  on the floor.

``align`` writes the calibration in a z-up world with the floor at z = 0, turning the world by
the smallest rotation that takes up to +z (the yaw is kept) (:mod:`mvgformer.geometry.alignment`).
``show`` prints the up direction estimated from the cameras with its uncertainty, and warns when it
is more than 30 degrees from +z or when the cameras do not determine it.

Formats: panoptic, shelf_campus, anipose, easymocap, xrprimer, opencv
(:mod:`mvgformer.geometry.calibration`). Errors name the file and field and exit with status 2.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..geometry import CalibrationError, Camera, CameraError, select_cameras
from ..geometry.alignment import align_cameras, parse_up, resolve_up, tilt_warning, up_line
from ..geometry.calibration import FORMATS, calibration_summary, format_from_name, read_calibration, write_calibration

KEYS = {
    "show": {"in", "in_format", "units", "image_size", "cameras", "rename"},
    "convert": {"in", "out", "format", "in_format", "units", "out_units", "image_size", "cameras", "rename"},
    "align": {
        "in",
        "out",
        "format",
        "in_format",
        "units",
        "out_units",
        "image_size",
        "cameras",
        "rename",
        "up",
        "floor",
        "ckpt",
        "input",
        "frames",
    },
}


class UsageError(ValueError):
    """A command line that cannot be run."""


def parse_args(argv: Sequence[str]) -> Tuple[str, Dict[str, str]]:
    """(command, {key: value}) from ``[command, key=value, ...]``; unknown keys are an error."""
    if not argv or argv[0] in ("-h", "--help", "help"):
        raise UsageError(__doc__ or "")
    command, rest = argv[0], argv[1:]
    if command not in KEYS:
        raise UsageError(f"unknown command '{command}' (show, convert, align)")
    args: Dict[str, str] = {}
    for token in rest:
        if "=" not in token:
            raise UsageError(f"'{token}': arguments are key=value (keys: {', '.join(sorted(KEYS[command]))})")
        key, value = token.split("=", 1)
        if key not in KEYS[command]:
            raise UsageError(f"{command}: unknown key '{key}' (keys: {', '.join(sorted(KEYS[command]))})")
        args[key] = value
    if "in" not in args:
        raise UsageError(f"{command}: in=FILE is required")
    if command in ("convert", "align") and "out" not in args:
        raise UsageError(f"{command}: out=FILE is required")
    return command, args


def _image_size(text: Optional[str]) -> Optional[Tuple[int, int]]:
    if text is None:
        return None
    parts = text.strip("[]()").replace("x", ",").split(",")
    try:
        w, h = (int(p) for p in parts)
    except ValueError:
        raise UsageError(f"image_size={text}: expected WIDTHxHEIGHT, e.g. 1920x1080") from None
    return w, h


def _names(text: Optional[str]) -> Optional[List[str]]:
    return None if text is None else [n.strip() for n in text.strip("[]").split(",") if n.strip()]


def load(args: Dict[str, str]) -> List[Camera]:
    """The cameras of ``in``, subset and renamed as asked."""
    cameras = read_calibration(
        args["in"], args.get("in_format", "auto"), _image_size(args.get("image_size")), args.get("units")
    )
    keep = _names(args.get("cameras"))
    if keep is not None:
        cameras = select_cameras(cameras, keep, where=args["in"])
    rename = _names(args.get("rename"))
    if rename is not None:
        if len(rename) != len(cameras):
            raise UsageError(f"rename: {len(rename)} names for {len(cameras)} cameras")
        if len(set(rename)) != len(rename):
            raise UsageError(f"rename: names repeat: {rename}")
        cameras = [replace(c, name=n) for c, n in zip(cameras, rename)]
    return cameras


def floor_argument(text: Optional[str]):
    """``floor=``: None, a height in mm, or the (N, 3) points of a text / .npy file (mm)."""
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        pass
    path = Path(text)
    if not path.is_file():
        raise UsageError(f"floor={text}: neither a height in mm nor a file of 3D floor points")
    try:
        points = (
            np.load(path)
            if path.suffix == ".npy"
            else np.loadtxt(path, delimiter="," if path.suffix == ".csv" else None)
        )
    except ValueError as exc:
        raise UsageError(f"floor={text}: cannot read 3D points (x y z per row, mm): {exc}") from None
    points = np.asarray(points, float)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise UsageError(f"floor={text}: expected rows of x y z (mm), got shape {points.shape}")
    return points


def run(argv: Sequence[str]) -> str:
    """Run one command; returns what it prints."""
    command, args = parse_args(argv)
    cameras = load(args)
    if command == "show":
        summary = f"{calibration_summary(cameras, args['in'])}\n{up_line(cameras)}"
        warning = tilt_warning(cameras, args["in"])
        return summary if warning is None else f"{summary}\nWARNING: {warning}"
    fmt = args.get("format") or format_from_name(args["out"])
    if fmt is None:
        raise UsageError(f"out={args['out']}: give format=... ({', '.join(FORMATS)}); the name does not tell")
    note = ""
    if command == "align":
        from_people = args.get("up") == "people"
        if from_people and args.get("floor", "auto") != "auto":
            raise UsageError("align: up=people finds the floor from the people too; leave floor= out (or floor=auto)")
        try:
            given = parse_up(args["up"]) if "up" in args and not from_people else None
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        up, estimate = resolve_up(cameras, given, args["in"], "up")  # ambiguous: an error asking for up=
        if from_people or args.get("floor") == "auto":
            from .floor import estimate_world
            from .predict import predict

            if "ckpt" not in args or "input" not in args:
                what = "up=people" if from_people else "floor=auto"
                raise UsageError(f"align: {what} needs ckpt=CHECKPOINT and input=FOOTAGE")
            frames = args.get("frames", "0:40:4")
            world = estimate_world(
                predict, cameras, args["ckpt"], args["input"], up, frames, where=args["in"], refine_up=from_people
            )
            floor, note_floor = world.floor, f", from {world.ankles} ankles"
        else:
            floor, note_floor = floor_argument(args.get("floor")), ""
        if from_people:
            up = world.up
            how = "from the people" if world.up_from_people else "from the cameras (the people did not measure it)"
            source = f"up {np.round(up, 4).tolist()} {how}, {world.up_moved_deg:.2f} deg from the cameras' estimate"
        elif estimate is None:
            source = f"up={args['up']}"
        else:
            source = f"up {np.round(up, 3).tolist()} from the cameras, uncertain by {estimate.uncertainty_deg:.1f} deg"
        cameras, alignment = align_cameras(cameras, up, floor)
        note = (
            f" (world turned by {alignment.turned_degrees():.1f} deg, {source}; "
            f"floor moved by {alignment.d[2]:+.1f} mm{note_floor})"
        )
    written = write_calibration(cameras, args["out"], fmt, args.get("out_units"))
    return f"wrote {len(cameras)} cameras as {fmt} to {written}{note}"


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Console-script entry point (``mvgformer-calib``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        print(run(argv))
    except UsageError as exc:
        print(f"mvgformer-calib: {exc}", file=sys.stderr)
        return 2
    except (CalibrationError, CameraError, OSError, ValueError, RuntimeError) as exc:  # incl. footage, floor
        print(f"mvgformer-calib: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
