"""Calibration files of the common multi-view tools, read into and written from :class:`Camera`.

Every reader returns cameras in the internal convention (OpenCV world-to-camera
``x_cam = R X + t``, t in mm, K in pixels, distortion ``(k1, k2, p1, p2, k3)``; see
``docs/your_own_cameras.md`` for each layout). Units are explicit: each format has a default
unit for its translations, ``units=`` overrides it, and lengths are converted to mm.

- ``anipose``: ``calibration.toml``, one ``[cam_N]`` table per camera with ``name``, ``size``
  [w, h], ``matrix``, ``distortions``, ``rotation`` (Rodrigues vector, world to camera),
  ``translation``; unit: the board's, mm by default (``[metadata] units`` when present).
- ``easymocap``: ``intri.yml`` (``names``, ``K_<n>``, ``dist_<n>`` or ``D_<n>``, optional
  ``H_<n>`` / ``W_<n>``) and ``extri.yml`` (``R_<n>`` Rodrigues, read first as EasyMocap does,
  else ``Rot_<n>`` matrix; ``T_<n>``), world to camera; image size from ``H_`` / ``W_`` or
  ``image_size=``; unit: metres (EasyMocap's rule).
- ``xrprimer``: one JSON per camera (a folder of them, or a JSON list) with ``class_name``,
  ``name``, ``width``, ``height``, ``intrinsic`` (3x3 or 4x4), ``extrinsic_r``, ``extrinsic_t``,
  ``world2cam`` (false: camera to world), ``convention``, ``k1``..``k6``, ``p1``, ``p2``; unit:
  metres (XRMoCap's datasets).
- ``opencv``: one FileStorage YAML with ``units``, ``num_cameras`` and maps ``camera_0``,
  ``camera_1``, ... holding ``name``, ``image_width``, ``image_height``, ``camera_matrix``,
  ``distortion_coefficients``, ``rotation`` (3x3, or a 3x1 Rodrigues vector) and
  ``translation``, world to camera; unit: the ``units`` entry, else mm.

The Panoptic and Shelf / Campus formats are in :mod:`.calibration_io`; :mod:`.calibration`
detects the format of a file and dispatches.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import cv2
import numpy as np

from .calibration_io import CalibrationError, _field, _load_json, _make_camera, _write_json
from .camera import Camera

PathLike = Union[str, Path]

try:  # Python 3.11+; older interpreters read TOML with the tomli package, if installed
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - depends on the interpreter
    try:
        import tomli as tomllib  # type: ignore[no-redef]
    except ModuleNotFoundError:
        tomllib = None  # type: ignore[assignment]

#: millimetres per unit
UNITS: Dict[str, float] = {"mm": 1.0, "cm": 10.0, "m": 1000.0}


def unit_scale(units: str, where: str) -> float:
    """Millimetres per ``units`` (mm, cm, m); anything else is an error naming ``where``."""
    if str(units) not in UNITS:
        raise CalibrationError(f"{where}: unknown units '{units}' (known: {', '.join(UNITS)})")
    return UNITS[str(units)]


def _check_plain_distortion(values: np.ndarray, path: Path, cam: str, field: str) -> np.ndarray:
    """(k1, k2, p1, p2, k3) from 4, 5 or 8 OpenCV coefficients; higher terms must be zero."""
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    if values.size not in (4, 5, 8):
        raise CalibrationError(
            f"{path}: camera '{cam}': field '{field}' must hold 4, 5 or 8 OpenCV coefficients, got {values.size}"
        )
    if values.size == 8 and np.any(values[5:] != 0):
        raise CalibrationError(
            f"{path}: camera '{cam}': field '{field}' uses the rational model "
            f"(k4, k5, k6 = {values[5:].tolist()}), which is not supported"
        )
    out = np.zeros(5)
    out[: min(5, values.size)] = values[:5]
    return out


def _rodrigues(rvec: np.ndarray) -> np.ndarray:
    return cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3, 1))[0]


# ----------------------------------------------------------------------------- anipose (TOML)
def read_anipose_calibration(path: PathLike, units: Optional[str] = None) -> List[Camera]:
    """Read aniposelib's ``calibration.toml`` (one ``[cam_N]`` table per camera, in the order
    aniposelib's ``CameraGroup.load`` gives: the table names sorted as text, so ``cam_10``
    comes before ``cam_2``).

    Args:
        units: the translation's unit; default ``[metadata] units`` if the file has it, else mm.
    """
    path = Path(path)
    if not path.is_file():
        raise CalibrationError(f"{path}: calibration file not found")
    if tomllib is None:  # pragma: no cover - depends on the interpreter
        raise CalibrationError(f"{path}: reading TOML needs Python 3.11+ or the tomli package (pip install tomli)")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise CalibrationError(f"{path}: not valid TOML ({exc})") from None
    meta = data.get("metadata") if isinstance(data.get("metadata"), dict) else {}
    scale = unit_scale(units or meta.get("units", "mm"), str(path))
    keys = [k for k in data if k != "metadata"]
    if not keys:
        raise CalibrationError(f"{path}: no camera tables ([cam_0], [cam_1], ...)")
    cameras = []
    for key in sorted(keys):
        entry = data[key]
        if not isinstance(entry, dict):
            raise CalibrationError(f"{path}: '{key}' is not a camera table")
        name = str(entry.get("name", key))
        if entry.get("fisheye", False):
            raise CalibrationError(f"{path}: camera '{name}': fisheye cameras are not supported")
        size = _field(entry, "size", (2,), path, name)
        if "distortions" not in entry:
            raise CalibrationError(f"{path}: camera '{name}': missing field 'distortions'")
        dist = _check_plain_distortion(
            _field(entry, "distortions", (np.size(entry["distortions"]),), path, name), path, name, "distortions"
        )
        cameras.append(
            _make_camera(
                path,
                name=name,
                K=_field(entry, "matrix", (3, 3), path, name),
                R=_rodrigues(_field(entry, "rotation", (3,), path, name)),
                t=_field(entry, "translation", (3,), path, name) * scale,
                dist=dist,
                width=int(size[0]),
                height=int(size[1]),
            )
        )
    return cameras


def _toml_value(value: Any) -> str:
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[ " + ", ".join(_toml_value(v) for v in list(value)) + ",]"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return repr(float(value))


def write_anipose_calibration(cameras: Sequence[Camera], path: PathLike, units: str = "mm") -> None:
    """Write ``calibration.toml`` in aniposelib's layout; ``[metadata] units`` records the unit."""
    scale = unit_scale(units, str(path))
    lines: List[str] = []
    for index, cam in enumerate(cameras):
        rvec = cv2.Rodrigues(np.asarray(cam.R, dtype=np.float64))[0].reshape(3)
        lines += [
            f"[cam_{index}]",
            f"name = {_toml_value(cam.name)}",
            f"size = {_toml_value([cam.width, cam.height])}",
            f"matrix = {_toml_value(cam.K.tolist())}",
            f"distortions = {_toml_value(cam.dist.tolist())}",
            f"rotation = {_toml_value(rvec.tolist())}",
            f"translation = {_toml_value((cam.t / scale).tolist())}",
            "",
        ]
    lines += ["[metadata]", "adjusted = false", "error = 0.0", f"units = {_toml_value(units)}", ""]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))


# ----------------------------------------------------------------------------- OpenCV FileStorage
def _open_storage(path: Path) -> cv2.FileStorage:
    if not path.is_file():
        raise CalibrationError(f"{path}: calibration file not found")
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except cv2.error as exc:
        raise CalibrationError(f"{path}: not a readable OpenCV FileStorage file ({str(exc).strip()})") from None
    if not fs.isOpened():
        raise CalibrationError(f"{path}: not a readable OpenCV FileStorage file")
    return fs


def _node_values(node: cv2.FileNode, path: Path, cam: str, key: str) -> np.ndarray:
    """The numbers of a matrix, sequence or scalar node, flattened."""
    if node.empty() or node.isNone():
        raise CalibrationError(f"{path}: camera '{cam}': missing field '{key}'")
    if node.isSeq():
        return np.array([node.at(i).real() for i in range(node.size())], dtype=np.float64)
    if node.isReal() or node.isInt():
        return np.array([node.real()])
    values = node.mat()
    if values is None:
        raise CalibrationError(f"{path}: camera '{cam}': field '{key}' is not a matrix")
    return np.asarray(values, dtype=np.float64).reshape(-1)


def _node_matrix(node: cv2.FileNode, path: Path, cam: str, key: str, shape: Tuple[int, ...]) -> np.ndarray:
    return _field({key: _node_values(node, path, cam, key)}, key, shape, path, cam)


def _node_strings(node: cv2.FileNode) -> List[str]:
    """A sequence node of names (numbers are accepted, as EasyMocap writes them)."""
    out = []
    for i in range(node.size()):
        item = node.at(i)
        out.append(item.string() if item.isString() else str(int(item.real())))
    return out


def _node_int(node: cv2.FileNode) -> Optional[int]:
    return None if node.empty() or node.isNone() else int(round(node.real()))


def _write_matrix_storage(fs: cv2.FileStorage, key: str, value: np.ndarray) -> None:
    fs.write(key, np.asarray(value, dtype=np.float64))


def _write_names(fs: cv2.FileStorage, key: str, names: Sequence[str]) -> None:
    fs.startWriteStruct(key, cv2.FileNode_SEQ)
    for name in names:
        fs.write("", str(name))
    fs.endWriteStruct()


def _unique_names(cameras: Sequence[Camera], path: PathLike) -> List[str]:
    names = [c.name for c in cameras]
    if len(set(names)) != len(names):
        raise CalibrationError(f"{path}: camera names repeat: {names}")
    return names


def _storage_name_ok(name: str, path: PathLike) -> None:
    """EasyMocap keys are ``K_<name>`` etc.: OpenCV FileStorage allows letters, digits and '_'."""
    if not name or not all(ch.isalnum() or ch == "_" for ch in name):
        raise CalibrationError(
            f"{path}: camera '{name}': EasyMocap keys (K_<name>, ...) allow letters, digits "
            f"and '_' only; rename the camera"
        )


def read_opencv_calibration(path: PathLike, units: Optional[str] = None) -> List[Camera]:
    """Read the plain OpenCV FileStorage layout of this module's docstring (YAML, or XML)."""
    path = Path(path)
    fs = _open_storage(path)
    try:
        unit_node = fs.getNode("units")
        file_units = unit_node.string() if not unit_node.empty() and unit_node.isString() else None
        scale = unit_scale(units or file_units or "mm", str(path))
        count = _node_int(fs.getNode("num_cameras"))
        if count is None or count <= 0:
            raise CalibrationError(
                f"{path}: missing field 'num_cameras' (a positive count, with maps camera_0, camera_1, ...)"
            )
        cameras = []
        for index in range(count):
            key = f"camera_{index}"
            node = fs.getNode(key)
            if node.empty() or not node.isMap():
                raise CalibrationError(f"{path}: 'num_cameras' is {count} but there is no map '{key}'")
            name_node = node.getNode("name")
            name = name_node.string() if not name_node.empty() and name_node.isString() else key
            width, height = _node_int(node.getNode("image_width")), _node_int(node.getNode("image_height"))
            if width is None or height is None:
                raise CalibrationError(f"{path}: camera '{name}': missing field 'image_width' / 'image_height'")
            rot_values = _node_values(node.getNode("rotation"), path, name, "rotation")
            if rot_values.size == 3:
                R = _rodrigues(rot_values)
            elif rot_values.size == 9:
                R = _field({"rotation": rot_values}, "rotation", (3, 3), path, name)
            else:
                raise CalibrationError(
                    f"{path}: camera '{name}': field 'rotation' must be 3x3 or a 3x1 Rodrigues "
                    f"vector, got {rot_values.size} numbers"
                )
            dist_node = node.getNode("distortion_coefficients")
            if dist_node.empty():
                raise CalibrationError(
                    f"{path}: camera '{name}': missing field 'distortion_coefficients' (write five zeros "
                    "for an undistorted camera)"
                )
            dist = _check_plain_distortion(
                _node_values(dist_node, path, name, "distortion_coefficients"), path, name, "distortion_coefficients"
            )
            cameras.append(
                _make_camera(
                    path,
                    name=name,
                    K=_node_matrix(node.getNode("camera_matrix"), path, name, "camera_matrix", (3, 3)),
                    R=R,
                    t=_node_matrix(node.getNode("translation"), path, name, "translation", (3,)) * scale,
                    dist=dist,
                    width=width,
                    height=height,
                )
            )
    finally:
        fs.release()
    return cameras


def write_opencv_calibration(cameras: Sequence[Camera], path: PathLike, units: str = "mm") -> None:
    """Write the plain OpenCV FileStorage layout (YAML by the ``.yml`` / ``.yaml`` suffix)."""
    scale = unit_scale(units, str(path))
    _unique_names(cameras, path)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    try:
        fs.write("units", units)
        fs.write("num_cameras", len(cameras))
        for index, cam in enumerate(cameras):
            fs.startWriteStruct(f"camera_{index}", cv2.FileNode_MAP)
            fs.write("name", cam.name)
            fs.write("image_width", int(cam.width))
            fs.write("image_height", int(cam.height))
            _write_matrix_storage(fs, "camera_matrix", cam.K)
            _write_matrix_storage(fs, "distortion_coefficients", cam.dist.reshape(1, 5))
            _write_matrix_storage(fs, "rotation", cam.R)
            _write_matrix_storage(fs, "translation", (cam.t / scale).reshape(3, 1))
            fs.endWriteStruct()
    finally:
        fs.release()


# ----------------------------------------------------------------------------- EasyMocap
def easymocap_files(path: PathLike) -> Tuple[Path, Path]:
    """(intri.yml, extri.yml) from a folder holding both or from either file."""
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    intri, extri = folder / "intri.yml", folder / "extri.yml"
    if path.is_file() and path.name not in ("intri.yml", "extri.yml"):
        raise CalibrationError(
            f"{path}: an EasyMocap calibration is a folder with intri.yml and extri.yml (or either of the two files)"
        )
    for f in (intri, extri):
        if not f.is_file():
            raise CalibrationError(
                f"{f}: EasyMocap calibration file not found (needs intri.yml and extri.yml side by side)"
            )
    return intri, extri


def read_easymocap_calibration(
    path: PathLike, units: Optional[str] = None, image_size: Optional[Tuple[int, int]] = None
) -> List[Camera]:
    """Read EasyMocap's ``intri.yml`` + ``extri.yml`` (T in metres unless ``units`` says otherwise).

    Args:
        path: the folder, or either file. image_size: (width, height) for cameras without
            ``H_<name>`` / ``W_<name>`` in intri.yml.
    """
    intri_path, extri_path = easymocap_files(path)
    scale = unit_scale(units or "m", str(extri_path))
    intri, extri = _open_storage(intri_path), _open_storage(extri_path)
    try:
        names_node = intri.getNode("names")
        if names_node.empty() or not names_node.isSeq():
            raise CalibrationError(f"{intri_path}: missing field 'names' (the list of camera names)")
        names = _node_strings(names_node)
        cameras = []
        for name in names:
            K = _node_matrix(intri.getNode(f"K_{name}"), intri_path, name, f"K_{name}", (3, 3))
            # EasyMocap's own reader: dist_<name>, else D_<name>
            dist_key = next((k for k in (f"dist_{name}", f"D_{name}") if not intri.getNode(k).empty()), None)
            if dist_key is None:
                raise CalibrationError(
                    f"{intri_path}: camera '{name}': missing field 'dist_{name}' (or 'D_{name}'); write five "
                    "zeros for an undistorted camera"
                )
            dist = _check_plain_distortion(
                _node_values(intri.getNode(dist_key), intri_path, name, dist_key), intri_path, name, dist_key
            )
            width, height = _node_int(intri.getNode(f"W_{name}")), _node_int(intri.getNode(f"H_{name}"))
            if width is None or height is None:
                if image_size is None:
                    raise CalibrationError(
                        f"{intri_path}: camera '{name}': no image size (fields 'W_{name}' / "
                        f"'H_{name}'); give image_size=[width,height]"
                    )
                width, height = (int(v) for v in image_size)
            # EasyMocap's own reader takes the Rodrigues vector R_<name>; Rot_<name> (the matrix it
            # also writes) only where R_ is missing
            rvec, rot = extri.getNode(f"R_{name}"), extri.getNode(f"Rot_{name}")
            if not rvec.empty() or rot.empty():
                R = _rodrigues(_node_matrix(rvec, extri_path, name, f"R_{name}", (3,)))
            else:
                R = _node_matrix(rot, extri_path, name, f"Rot_{name}", (3, 3))
            T = _node_matrix(extri.getNode(f"T_{name}"), extri_path, name, f"T_{name}", (3,))
            cameras.append(
                _make_camera(extri_path, name=name, K=K, R=R, t=T * scale, dist=dist, width=width, height=height)
            )
    finally:
        intri.release()
        extri.release()
    if not cameras:
        raise CalibrationError(f"{intri_path}: 'names' is empty")
    return cameras


def write_easymocap_calibration(cameras: Sequence[Camera], path: PathLike, units: str = "m") -> Path:
    """Write ``intri.yml`` and ``extri.yml`` into the folder ``path`` (or beside ``path``'s
    intri.yml / extri.yml); returns the folder. Image sizes go in ``H_<name>`` / ``W_<name>``."""
    path = Path(path)
    folder = path.parent if path.name in ("intri.yml", "extri.yml") else path
    folder.mkdir(parents=True, exist_ok=True)
    scale = unit_scale(units, str(folder))
    names = _unique_names(cameras, folder)
    for name in names:
        _storage_name_ok(name, folder)
    intri = cv2.FileStorage(str(folder / "intri.yml"), cv2.FILE_STORAGE_WRITE)
    extri = cv2.FileStorage(str(folder / "extri.yml"), cv2.FILE_STORAGE_WRITE)
    try:
        _write_names(intri, "names", names)
        _write_names(extri, "names", names)
        for cam in cameras:
            _write_matrix_storage(intri, f"K_{cam.name}", cam.K)
            _write_matrix_storage(intri, f"dist_{cam.name}", cam.dist.reshape(1, 5))
            intri.write(f"H_{cam.name}", int(cam.height))
            intri.write(f"W_{cam.name}", int(cam.width))
            R = np.asarray(cam.R, dtype=np.float64)
            _write_matrix_storage(extri, f"R_{cam.name}", cv2.Rodrigues(R)[0])
            _write_matrix_storage(extri, f"Rot_{cam.name}", R)
            _write_matrix_storage(extri, f"T_{cam.name}", (cam.t / scale).reshape(3, 1))
    finally:
        intri.release()
        extri.release()
    return folder


# ----------------------------------------------------------------------------- XRPrimer / XRMoCap
XRPRIMER_CLASSES = ("PinholeCameraParameter", "FisheyeCameraParameter")


def _xrprimer_entries(path: Path) -> List[Tuple[Path, Mapping[str, Any]]]:
    if path.is_dir():
        files = sorted(path.glob("*.json"))
        if not files:
            raise CalibrationError(f"{path}: no XRPrimer camera files (*.json) in the folder")
        return [(f, _load_json(f)) for f in files]
    data = _load_json(path)
    if isinstance(data, list):
        return [(path, d) for d in data]
    return [(path, data)]


def _xrprimer_camera(where: Path, entry: Any, index: int, scale: float) -> Camera:
    if not isinstance(entry, dict):
        raise CalibrationError(f"{where}: camera #{index}: entry is not an object")
    name = str(entry.get("name", f"#{index}"))
    cls = entry.get("class_name", "PinholeCameraParameter")
    if cls not in XRPRIMER_CLASSES:
        raise CalibrationError(
            f"{where}: camera '{name}': field 'class_name' is '{cls}'; supported: {', '.join(XRPRIMER_CLASSES)}"
        )
    convention = entry.get("convention", "opencv")
    if convention != "opencv":
        raise CalibrationError(
            f"{where}: camera '{name}': field 'convention' is '{convention}'; only 'opencv' "
            f"cameras are supported (convert it with XRPrimer first)"
        )
    for key in ("width", "height"):
        if key not in entry:
            raise CalibrationError(f"{where}: camera '{name}': missing field '{key}'")
    raw = np.asarray(entry.get("intrinsic", []), dtype=np.float64)
    if raw.shape == (4, 4):
        K = np.array([raw[0, :3], raw[1, :3], [0.0, 0.0, 1.0]])
    else:
        K = _field(entry, "intrinsic", (3, 3), where, name)
    R = _field(entry, "extrinsic_r", (3, 3), where, name)
    T = _field(entry, "extrinsic_t", (3,), where, name) * scale
    if not bool(entry.get("world2cam", True)):  # camera-to-world: invert
        R, T = R.T, -R.T @ T
    coeffs = [float(entry.get(k, 0.0)) for k in ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")]
    dist = _check_plain_distortion(np.array(coeffs), where, name, "k1..k6, p1, p2")
    return _make_camera(
        where, name=name, K=K, R=R, t=T, dist=dist, width=int(entry["width"]), height=int(entry["height"])
    )


def read_xrprimer_calibration(path: PathLike, units: Optional[str] = None) -> List[Camera]:
    """Read XRPrimer camera JSON: a folder of per-camera files (name order), one file, or a list.

    Translations are in metres unless ``units`` says otherwise.
    """
    path = Path(path)
    if not path.exists():
        raise CalibrationError(f"{path}: calibration file not found")
    scale = unit_scale(units or "m", str(path))
    return [_xrprimer_camera(where, entry, i, scale) for i, (where, entry) in enumerate(_xrprimer_entries(path))]


def xrprimer_entry(cam: Camera, units: str = "m") -> Dict[str, Any]:
    """One camera as an XRPrimer ``FisheyeCameraParameter`` object (it carries distortion)."""
    scale = unit_scale(units, cam.name)
    k1, k2, p1, p2, k3 = (float(v) for v in cam.dist)
    K4 = [
        [cam.K[0, 0], cam.K[0, 1], cam.K[0, 2], 0.0],
        [0.0, cam.K[1, 1], cam.K[1, 2], 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 1.0, 0.0],
    ]
    return {
        "class_name": "FisheyeCameraParameter",
        "name": cam.name,
        "height": cam.height,
        "width": cam.width,
        "intrinsic": K4,
        "extrinsic_r": cam.R.tolist(),
        "extrinsic_t": (cam.t / scale).tolist(),
        "convention": "opencv",
        "world2cam": True,
        "k1": k1,
        "k2": k2,
        "k3": k3,
        "k4": 0.0,
        "k5": 0.0,
        "k6": 0.0,
        "p1": p1,
        "p2": p2,
    }


def write_xrprimer_calibration(cameras: Sequence[Camera], path: PathLike, units: str = "m") -> Path:
    """Write a folder with one XRPrimer JSON per camera (``<name>.json``), or one list file when
    ``path`` ends in ``.json``; returns ``path``."""
    path = Path(path)
    _unique_names(cameras, path)
    entries = [xrprimer_entry(c, units) for c in cameras]
    if path.suffix == ".json":
        _write_json(entries, path)
        return path
    path.mkdir(parents=True, exist_ok=True)
    for i, (cam, entry) in enumerate(zip(cameras, entries)):
        safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in cam.name)
        _write_json(entry, path / f"{i:02d}_{safe}.json")
    return path
