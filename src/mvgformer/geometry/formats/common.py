"""What every calibration format shares: the error, JSON files, the field / unit / distortion checks
and the :class:`Format` record that a format module gives the table (:mod:`.formats`).

Every reader returns cameras in the internal convention (OpenCV world-to-camera
``x_cam = R X + t``, t in mm, K in pixels, distortion ``(k1, k2, p1, p2, k3)``). Lengths are
converted with :func:`unit_scale`; a field that is missing, not numeric, of the wrong size or not
finite is a :class:`CalibrationError` naming the file, the camera and the field.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import cv2
import numpy as np

from ..camera import Camera, CameraError

PathLike = Union[str, Path]

#: millimetres per unit
UNITS: Dict[str, float] = {"mm": 1.0, "cm": 10.0, "m": 1000.0}


class CalibrationError(ValueError):
    """A calibration file that cannot be read; the message names file, camera and field."""


def unit_scale(units: str, where: str) -> float:
    """Millimetres per ``units`` (mm, cm, m); anything else is an error naming ``where``."""
    if str(units) not in UNITS:
        raise CalibrationError(f"{where}: unknown units '{units}' (known: {', '.join(UNITS)})")
    return UNITS[str(units)]


# ----------------------------------------------------------------------------- files
def load_json(path: Path) -> Any:
    """The parsed JSON of ``path``; a missing, unreadable, empty or invalid file is an error."""
    if not path.is_file():
        raise CalibrationError(f"{path}: calibration file not found")
    try:
        text = path.read_text()
    except OSError as exc:
        raise CalibrationError(f"{path}: cannot read ({exc})") from None
    if not text.strip():
        raise CalibrationError(f"{path}: file is empty")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise CalibrationError(f"{path}: not valid JSON ({exc})") from None


def write_json(obj: Any, path: PathLike) -> None:
    """Write ``obj`` as indented JSON, making the parent folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=1))


# ----------------------------------------------------------------------------- checks
def field(entry: Mapping, key: str, shape: Tuple[int, ...], path: Path, cam: str) -> np.ndarray:
    """``entry[key]`` as finite float64 numbers of ``shape`` (any layout of as many numbers)."""
    if key not in entry:
        raise CalibrationError(f"{path}: camera '{cam}': missing field '{key}'")
    try:
        arr = np.asarray(entry[key], dtype=np.float64)
    except (TypeError, ValueError):
        raise CalibrationError(f"{path}: camera '{cam}': field '{key}' is not numeric") from None
    if arr.size != int(np.prod(shape)):
        raise CalibrationError(
            f"{path}: camera '{cam}': field '{key}' must hold {int(np.prod(shape))} numbers "
            f"(shape {shape}), got shape {arr.shape}"
        )
    arr = arr.reshape(shape)
    if not np.all(np.isfinite(arr)):
        raise CalibrationError(f"{path}: camera '{cam}': field '{key}' has non-finite values")
    return arr


def plain_distortion(values: np.ndarray, path: Path, cam: str, key: str) -> np.ndarray:
    """(k1, k2, p1, p2, k3) (5,) from 4, 5 or 8 OpenCV coefficients; higher terms must be zero."""
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    if values.size not in (4, 5, 8):
        raise CalibrationError(
            f"{path}: camera '{cam}': field '{key}' must hold 4, 5 or 8 OpenCV coefficients, got {values.size}"
        )
    if values.size == 8 and np.any(values[5:] != 0):
        raise CalibrationError(
            f"{path}: camera '{cam}': field '{key}' uses the rational model "
            f"(k4, k5, k6 = {values[5:].tolist()}), which is not supported"
        )
    out = np.zeros(5)
    out[: min(5, values.size)] = values[:5]
    return out


def rodrigues(rvec: np.ndarray) -> np.ndarray:
    """The rotation matrix (3, 3) of a Rodrigues vector (3,)."""
    return cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3, 1))[0]


def make_camera(path: Path, **kwargs) -> Camera:
    """``Camera(**kwargs)``; its own checks (orthonormal R, positive focal, ...) name ``path``."""
    try:
        return Camera(**kwargs)
    except CameraError as exc:
        raise CalibrationError(f"{path}: {exc}") from None


def unique_names(cameras: Sequence[Camera], path: PathLike) -> List[str]:
    """The cameras' names; a repeated name is an error (formats keyed by name would lose one)."""
    names = [c.name for c in cameras]
    if len(set(names)) != len(names):
        raise CalibrationError(f"{path}: camera names repeat: {names}")
    return names


# ----------------------------------------------------------------------------- the table's record
class Probe:
    """A file or folder whose format is being detected; reads (and parses) it once for all formats."""

    HEAD = 200000

    def __init__(self, path: Path) -> None:
        self.path = path
        self._text: Optional[str] = None
        self._json: Any = None
        self._parsed = False

    def text(self) -> str:
        """The whole text (undecodable bytes replaced)."""
        if self._text is None:
            try:
                self._text = self.path.read_text(errors="replace")
            except OSError as exc:
                raise CalibrationError(f"{self.path}: cannot read ({exc})") from None
        return self._text

    def head(self) -> str:
        """The first :attr:`HEAD` characters."""
        return self.text()[: self.HEAD]

    def json(self) -> Any:
        """The parsed JSON; invalid JSON is an error."""
        if not self._parsed:
            try:
                self._json = json.loads(self.text())
            except json.JSONDecodeError as exc:
                raise CalibrationError(f"{self.path}: not valid JSON ({exc})") from None
            self._parsed = True
        return self._json


def _never(path: Path) -> bool:
    return False


@dataclass(frozen=True)
class Format:
    """One calibration format, as its module gives it to the table.

    Attributes:
        name: the format's name (``format=`` of :func:`read_calibration`).
        read: ``read(path, units, image_size) -> cameras``; ``units`` None for the default,
            ``image_size`` (width, height) or None.
        write: ``write(cameras, path, units) -> the path written`` (``units`` always given).
        default_units: the unit of the file's translations when ``units`` is not given.
        units_fixed: the format stores ``default_units`` only; another ``units=`` is an error.
        suffixes: the file suffixes (lower case) that may hold the format.
        claims: whether a file or folder of a matching suffix is this format (tried in table
            order); None: the suffix alone says so.
        hint: what ``claims`` looks for in a file, for the error when no format claims it.
        folder: what a folder of this format holds ("" where the format is never a folder).
        named: whether an output file name implies this format (``mvgformer-calib convert``).
    """

    name: str
    read: Callable[[Path, Optional[str], Optional[Tuple[int, int]]], List[Camera]]
    write: Callable[[Sequence[Camera], Path, str], Path]
    default_units: str
    suffixes: Tuple[str, ...]
    units_fixed: bool = False
    claims: Optional[Callable[[Probe], bool]] = None
    hint: str = ""
    folder: str = ""
    named: Callable[[Path], bool] = _never
