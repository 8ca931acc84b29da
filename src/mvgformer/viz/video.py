"""MP4s of a rig's footage with the predictions drawn in (``mvgformer-predict video=true``)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import List, Sequence

import cv2
import numpy as np

from ..geometry import Camera


class VideoWriteError(OSError):
    """A video that cannot be written (no MP4 encoder, an unwritable folder)."""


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
                raise VideoWriteError(f"cannot write the video {t} (no MP4 encoder in this OpenCV build?)")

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
