"""Calibration files of the common multi-view tools: one module per format, and the table.

Each format module (:mod:`.panoptic`, :mod:`.shelf_campus`, :mod:`.anipose`, :mod:`.easymocap`,
:mod:`.xrprimer`, :mod:`.opencv`) holds its reader, its writer and a :class:`~.common.Format`
record ``FORMAT`` (units, suffixes, how to recognise a file); the checks they share (fields,
units, distortion, the error) are in :mod:`.common`, FileStorage access in :mod:`.filestorage`.
:data:`TABLE` lists the formats; :func:`detect_format`, :func:`read_calibration` and
:func:`write_calibration` dispatch through it. A new format is one new module with its
``FORMAT`` and one entry in :data:`TABLE`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

from ..camera import Camera
from . import anipose, easymocap, opencv, panoptic, shelf_campus, xrprimer
from .common import CalibrationError, Format, PathLike, Probe, unit_scale

#: every format, in detection order: the first whose suffixes match and that claims a file wins
TABLE: Tuple[Format, ...] = (
    panoptic.FORMAT,
    shelf_campus.FORMAT,
    anipose.FORMAT,
    easymocap.FORMAT,
    xrprimer.FORMAT,
    opencv.FORMAT,
)
BY_NAME: Dict[str, Format] = {f.name: f for f in TABLE}
FORMATS: Tuple[str, ...] = tuple(BY_NAME)


def get_format(name: str, path: PathLike) -> Format:
    """The table's entry named ``name``; an unknown name is an error naming ``path``."""
    if name not in BY_NAME:
        raise CalibrationError(f"{path}: unknown calibration format '{name}' ({', '.join(FORMATS)})")
    return BY_NAME[name]


def _listing(hints: Sequence[str]) -> str:
    return " or ".join(hints) if len(hints) < 3 else ", ".join(hints[:-1]) + " or " + hints[-1]


def detect_format(path: PathLike) -> str:
    """The format of a calibration file or folder (one of ``FORMATS``).

    A folder is EasyMocap (intri.yml + extri.yml) or XRPrimer (per-camera ``*.json``); a file is
    told by its suffix (``.toml`` anipose; ``.yml`` / ``.yaml`` / ``.xml`` EasyMocap when named
    intri / extri or holding ``names`` + ``K_``, else OpenCV; ``.json`` by its keys).
    """
    path = Path(path)
    if path.is_dir():
        candidates = [f for f in TABLE if f.folder]
    elif not path.is_file():
        raise CalibrationError(f"{path}: calibration file not found")
    else:
        suffix = path.suffix.lower()
        candidates = [f for f in TABLE if suffix in f.suffixes]
        if not candidates:
            known = list(dict.fromkeys(s for f in TABLE for s in f.suffixes))
            raise CalibrationError(
                f"{path}: unknown calibration file type '{suffix}' ({', '.join(known)}, or a folder); "
                f"give format=... ({', '.join(FORMATS)})"
            )
    probe = Probe(path)
    for fmt in candidates:
        if fmt.claims is None or fmt.claims(probe):
            return fmt.name
    if path.is_dir():
        found = "found neither" if len(candidates) == 2 else "found none of them"
        raise CalibrationError(
            f"{path}: a calibration folder holds {_listing([f.folder for f in candidates])}; {found}"
        )
    raise CalibrationError(
        f"{path}: cannot tell the calibration format of this {suffix[1:].upper()} file "
        f"({', '.join(f.hint for f in candidates)}); give format=..."
    )


def _check_units(fmt: Format, units: Optional[str], path: PathLike) -> None:
    if units is not None and fmt.units_fixed and units != fmt.default_units:
        raise CalibrationError(
            f"{path}: the {fmt.name} format stores {fmt.default_units}; units={units} does not apply"
        )


def read_calibration(
    path: PathLike,
    format: str = "auto",
    image_size: Optional[Tuple[int, int]] = None,
    units: Optional[str] = None,
) -> List[Camera]:
    """Read a calibration of any supported format into cameras of the internal convention (mm).

    Args:
        path: the file (or folder for EasyMocap / XRPrimer).
        format: one of ``FORMATS`` or ``"auto"`` (:func:`detect_format`).
        image_size: (width, height) for formats that may not store it (Shelf / Campus,
            EasyMocap without ``H_`` / ``W_``).
        units: the unit of the file's translations where the format leaves it open (anipose,
            EasyMocap, XRPrimer, OpenCV); each format's ``default_units`` otherwise.
    """
    fmt = BY_NAME[detect_format(path)] if format in (None, "auto") else get_format(format, path)
    _check_units(fmt, units, path)
    if units is not None:
        unit_scale(units, str(path))
    size = tuple(int(v) for v in image_size) if image_size is not None else None
    return fmt.read(Path(path), units, size)


def write_calibration(cameras: Sequence[Camera], path: PathLike, format: str, units: Optional[str] = None) -> Path:
    """Write cameras in ``format`` (one of ``FORMATS``); ``units`` where the format allows a choice.

    Returns the path written (the folder for EasyMocap and a per-camera XRPrimer folder).
    """
    fmt = get_format(format, path)
    if not cameras:
        raise CalibrationError(f"{path}: no cameras to write")
    _check_units(fmt, units, path)
    return Path(fmt.write(cameras, Path(path), units or fmt.default_units))


def format_from_name(path: PathLike) -> Optional[str]:
    """The output format a file name implies (``.toml`` anipose, ``intri.yml`` / ``extri.yml``
    EasyMocap, other ``.yml`` / ``.yaml`` OpenCV), or None where it is ambiguous (``.json``, folders)."""
    path = Path(path)
    return next((f.name for f in TABLE if f.named(path)), None)


__all__ = [
    "BY_NAME",
    "FORMATS",
    "TABLE",
    "CalibrationError",
    "Format",
    "detect_format",
    "format_from_name",
    "get_format",
    "read_calibration",
    "unit_scale",
    "write_calibration",
]
