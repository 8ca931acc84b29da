"""EasyMocap's ``intri.yml`` + ``extri.yml`` (OpenCV FileStorage): reader and writer.

``intri.yml``: ``names``, ``K_<n>``, ``dist_<n>`` or ``D_<n>``, optional ``H_<n>`` / ``W_<n>``;
``extri.yml``: ``R_<n>`` (Rodrigues, read first as EasyMocap does, else the ``Rot_<n>`` matrix)
and ``T_<n>``, world to camera. Image size from ``H_`` / ``W_`` or ``image_size=``; unit: metres
(EasyMocap's rule).
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional, Sequence, Tuple

import cv2
import numpy as np

from ..camera import Camera
from .common import (
    CalibrationError,
    Format,
    PathLike,
    Probe,
    make_camera,
    plain_distortion,
    rodrigues,
    unique_names,
    unit_scale,
)
from .filestorage import node_int, node_matrix, node_strings, node_values, open_storage, write_matrix, write_names

FILES = ("intri.yml", "extri.yml")


def easymocap_files(path: PathLike) -> Tuple[Path, Path]:
    """(intri.yml, extri.yml) from a folder holding both or from either file."""
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    intri, extri = folder / "intri.yml", folder / "extri.yml"
    if path.is_file() and path.name not in FILES:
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
    intri, extri = open_storage(intri_path), open_storage(extri_path)
    try:
        names_node = intri.getNode("names")
        if names_node.empty() or not names_node.isSeq():
            raise CalibrationError(f"{intri_path}: missing field 'names' (the list of camera names)")
        names = node_strings(names_node)
        cameras = []
        for name in names:
            K = node_matrix(intri.getNode(f"K_{name}"), intri_path, name, f"K_{name}", (3, 3))
            # EasyMocap's own reader: dist_<name>, else D_<name>
            dist_key = next((k for k in (f"dist_{name}", f"D_{name}") if not intri.getNode(k).empty()), None)
            if dist_key is None:
                raise CalibrationError(
                    f"{intri_path}: camera '{name}': missing field 'dist_{name}' (or 'D_{name}'); write five "
                    "zeros for an undistorted camera"
                )
            dist = plain_distortion(
                node_values(intri.getNode(dist_key), intri_path, name, dist_key), intri_path, name, dist_key
            )
            width, height = node_int(intri.getNode(f"W_{name}")), node_int(intri.getNode(f"H_{name}"))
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
                R = rodrigues(node_matrix(rvec, extri_path, name, f"R_{name}", (3,)))
            else:
                R = node_matrix(rot, extri_path, name, f"Rot_{name}", (3, 3))
            T = node_matrix(extri.getNode(f"T_{name}"), extri_path, name, f"T_{name}", (3,))
            cameras.append(
                make_camera(extri_path, name=name, K=K, R=R, t=T * scale, dist=dist, width=width, height=height)
            )
    finally:
        intri.release()
        extri.release()
    if not cameras:
        raise CalibrationError(f"{intri_path}: 'names' is empty")
    return cameras


def _storage_name_ok(name: str, path: PathLike) -> None:
    """EasyMocap keys are ``K_<name>`` etc.: OpenCV FileStorage allows letters, digits and '_'."""
    if not name or not all(ch.isalnum() or ch == "_" for ch in name):
        raise CalibrationError(
            f"{path}: camera '{name}': EasyMocap keys (K_<name>, ...) allow letters, digits "
            f"and '_' only; rename the camera"
        )


def write_easymocap_calibration(cameras: Sequence[Camera], path: PathLike, units: str = "m") -> Path:
    """Write ``intri.yml`` and ``extri.yml`` into the folder ``path`` (or beside ``path``'s
    intri.yml / extri.yml); returns the folder. Image sizes go in ``H_<name>`` / ``W_<name>``."""
    path = Path(path)
    folder = path.parent if path.name in FILES else path
    folder.mkdir(parents=True, exist_ok=True)
    scale = unit_scale(units, str(folder))
    names = unique_names(cameras, folder)
    for name in names:
        _storage_name_ok(name, folder)
    intri = cv2.FileStorage(str(folder / "intri.yml"), cv2.FILE_STORAGE_WRITE)
    extri = cv2.FileStorage(str(folder / "extri.yml"), cv2.FILE_STORAGE_WRITE)
    try:
        write_names(intri, "names", names)
        write_names(extri, "names", names)
        for cam in cameras:
            write_matrix(intri, f"K_{cam.name}", cam.K)
            write_matrix(intri, f"dist_{cam.name}", cam.dist.reshape(1, 5))
            intri.write(f"H_{cam.name}", int(cam.height))
            intri.write(f"W_{cam.name}", int(cam.width))
            R = np.asarray(cam.R, dtype=np.float64)
            write_matrix(extri, f"R_{cam.name}", cv2.Rodrigues(R)[0])
            write_matrix(extri, f"Rot_{cam.name}", R)
            write_matrix(extri, f"T_{cam.name}", (cam.t / scale).reshape(3, 1))
    finally:
        intri.release()
        extri.release()
    return folder


def _claims(probe: Probe) -> bool:
    path = probe.path
    if path.is_dir():
        return any((path / f).is_file() for f in FILES)
    if path.name in FILES:
        return True
    text = probe.head()
    return "names" in text and ("K_" in text or "Rot_" in text)


FORMAT = Format(
    name="easymocap",
    read=read_easymocap_calibration,
    write=write_easymocap_calibration,
    default_units="m",
    suffixes=(".yml", ".yaml", ".xml"),
    claims=_claims,
    hint="EasyMocap has 'names' and 'K_<name>'",
    folder="intri.yml + extri.yml (EasyMocap)",
    named=lambda path: path.name in FILES,
)
