"""OpenCV FileStorage (YAML / XML) nodes read and written with the checks of :mod:`.common`:
shared by the formats stored that way (:mod:`.opencv`, :mod:`.easymocap`)."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional, Sequence, Tuple

import cv2
import numpy as np

from .common import CalibrationError, field


def open_storage(path: Path) -> cv2.FileStorage:
    """``path`` opened for reading; a missing or unreadable file is an error."""
    if not path.is_file():
        raise CalibrationError(f"{path}: calibration file not found")
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except cv2.error as exc:
        raise CalibrationError(f"{path}: not a readable OpenCV FileStorage file ({str(exc).strip()})") from None
    if not fs.isOpened():
        raise CalibrationError(f"{path}: not a readable OpenCV FileStorage file")
    return fs


def node_values(node: cv2.FileNode, path: Path, cam: str, key: str) -> np.ndarray:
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


def node_matrix(node: cv2.FileNode, path: Path, cam: str, key: str, shape: Tuple[int, ...]) -> np.ndarray:
    """A node's numbers checked as :func:`.common.field` checks them, reshaped to ``shape``."""
    return field({key: node_values(node, path, cam, key)}, key, shape, path, cam)


def node_strings(node: cv2.FileNode) -> List[str]:
    """A sequence node of names (numbers are accepted, as EasyMocap writes them)."""
    out = []
    for i in range(node.size()):
        item = node.at(i)
        out.append(item.string() if item.isString() else str(int(item.real())))
    return out


def node_int(node: cv2.FileNode) -> Optional[int]:
    """An integer node, or None where it is missing."""
    return None if node.empty() or node.isNone() else int(round(node.real()))


def write_matrix(fs: cv2.FileStorage, key: str, value: np.ndarray) -> None:
    """``value`` as a float64 matrix node."""
    fs.write(key, np.asarray(value, dtype=np.float64))


def write_names(fs: cv2.FileStorage, key: str, names: Sequence[str]) -> None:
    """``names`` as a sequence node of strings."""
    fs.startWriteStruct(key, cv2.FileNode_SEQ)
    for name in names:
        fs.write("", str(name))
    fs.endWriteStruct()
