"""A plain OpenCV FileStorage calibration (YAML, or XML): reader and writer.

``units``, ``num_cameras`` and maps ``camera_0``, ``camera_1``, ... holding ``name``,
``image_width``, ``image_height``, ``camera_matrix``, ``distortion_coefficients``, ``rotation``
(3x3, or a 3x1 Rodrigues vector) and ``translation``, world to camera; unit: the ``units`` entry,
else mm. The table gives it every ``.yml`` / ``.yaml`` / ``.xml`` file no other format claims.
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional, Sequence

import cv2

from ..camera import Camera
from .common import (
    CalibrationError,
    Format,
    PathLike,
    field,
    make_camera,
    plain_distortion,
    rodrigues,
    unique_names,
    unit_scale,
)
from .filestorage import node_int, node_matrix, node_values, open_storage, write_matrix

SUFFIXES = (".yml", ".yaml", ".xml")


def read_opencv_calibration(path: PathLike, units: Optional[str] = None) -> List[Camera]:
    """Read the plain OpenCV FileStorage layout of this module's docstring (YAML, or XML)."""
    path = Path(path)
    fs = open_storage(path)
    try:
        unit_node = fs.getNode("units")
        file_units = unit_node.string() if not unit_node.empty() and unit_node.isString() else None
        scale = unit_scale(units or file_units or "mm", str(path))
        count = node_int(fs.getNode("num_cameras"))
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
            width, height = node_int(node.getNode("image_width")), node_int(node.getNode("image_height"))
            if width is None or height is None:
                raise CalibrationError(f"{path}: camera '{name}': missing field 'image_width' / 'image_height'")
            rot_values = node_values(node.getNode("rotation"), path, name, "rotation")
            if rot_values.size == 3:
                R = rodrigues(rot_values)
            elif rot_values.size == 9:
                R = field({"rotation": rot_values}, "rotation", (3, 3), path, name)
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
            dist = plain_distortion(
                node_values(dist_node, path, name, "distortion_coefficients"), path, name, "distortion_coefficients"
            )
            cameras.append(
                make_camera(
                    path,
                    name=name,
                    K=node_matrix(node.getNode("camera_matrix"), path, name, "camera_matrix", (3, 3)),
                    R=R,
                    t=node_matrix(node.getNode("translation"), path, name, "translation", (3,)) * scale,
                    dist=dist,
                    width=width,
                    height=height,
                )
            )
    finally:
        fs.release()
    return cameras


def write_opencv_calibration(cameras: Sequence[Camera], path: PathLike, units: str = "mm") -> Path:
    """Write the plain OpenCV FileStorage layout (YAML by the ``.yml`` / ``.yaml`` suffix); returns
    ``path``."""
    scale = unit_scale(units, str(path))
    unique_names(cameras, path)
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
            write_matrix(fs, "camera_matrix", cam.K)
            write_matrix(fs, "distortion_coefficients", cam.dist.reshape(1, 5))
            write_matrix(fs, "rotation", cam.R)
            write_matrix(fs, "translation", (cam.t / scale).reshape(3, 1))
            fs.endWriteStruct()
    finally:
        fs.release()
    return path


FORMAT = Format(
    name="opencv",
    read=lambda path, units, image_size: read_opencv_calibration(path, units),
    write=write_opencv_calibration,
    default_units="mm",
    suffixes=SUFFIXES,
    named=lambda path: path.suffix.lower() in SUFFIXES,
)
