"""Synchronised footage of a calibrated rig: one image folder or one video per camera.

:func:`open_footage` matches the cameras of a calibration to the entries of an input folder:

- ``<input>/<camera>/`` a folder of images (``.jpg``, ``.jpeg``, ``.png``, ``.bmp``, ``.tif``,
  ``.tiff``): frames are matched across cameras by sorted file order (``match=sorted``, names
  sorted as text in every folder) or by the last number in each file name (``match=number``).
  ``auto`` decides for the whole rig: ``number`` when every name of every folder holds a
  distinct number, ``sorted`` when no folder is numbered, and an error naming the file when
  some folders are numbered and another is not (their orders would disagree);
- ``<input>/<camera>.<ext>`` a video (``.mp4``, ``.avi``, ``.mov``, ``.mkv``, ``.webm``, read
  with OpenCV's VideoCapture): frames are matched by index. Videos of different frame rates
  are an error unless ``mixed_fps`` allows them.

``offsets`` shifts a camera's frames, the same way for every kind of footage: rig frame ``i`` is
that camera's frame ``i + offset`` (its file number, or its index in a video or a sorted
folder); offsets may be negative. The rig's frames are those every camera has; frames a camera
has before the rig's first frame are skipped, any other frame that not every camera has is an
error unless ``trim``. A rig frame's
``frame_id`` is the first camera's own frame number (file number or index) of that frame.
Every problem is a :class:`FootageError` naming the camera and file: a camera with no input, an
input that matches no camera, different frame counts (each camera's count is listed; ``trim``
keeps the frames all cameras have), a camera none of whose frames can be read, an image whose
size differs from the calibration (checked on each camera's first readable frame).

One frame that cannot be read (a corrupt or truncated image, a video frame that does not
decode, an image of another size) is an :class:`UnreadableFrame` from :meth:`Footage.read`;
:meth:`Footage.read_views` instead returns what it could read and one :class:`BadView` (camera,
file, reason) per view it could not, so a long run can skip the frame and record why. A JPEG
that ends before its end-of-image marker is unreadable: OpenCV would decode it silently, with the
missing part grey.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence, Tuple, Union

import cv2
import numpy as np

from ..geometry import Camera

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".webm")


class FootageError(ValueError):
    """Input footage that does not fit its calibration; the message names camera and file."""


@dataclass(frozen=True)
class BadView:
    """One camera's view of a frame that cannot be read: the camera, the file (for a video,
    ``<path> frame <index>``) and why."""

    camera: str
    file: str
    reason: str

    def as_dict(self) -> Dict[str, str]:
        return {"camera": self.camera, "file": self.file, "reason": self.reason}

    def message(self) -> str:
        return f"camera '{self.camera}': {self.file}: {self.reason}"


class UnreadableFrame(FootageError):
    """A view of a frame that cannot be read (:attr:`view` says which and why)."""

    def __init__(self, message: str, view: BadView) -> None:
        super().__init__(message)
        self.view = view


def _jpeg_truncated(data: np.ndarray) -> bool:
    """Whether JPEG bytes end before the end-of-image marker of their last scan (a cut-off
    file; an EXIF thumbnail's marker comes before the main image's scans)."""
    raw = data.tobytes()
    return raw.rfind(b"\xff\xd9") < raw.rfind(b"\xff\xda")


def _last_number(name: str) -> Optional[int]:
    numbers = re.findall(r"\d+", Path(name).stem)
    return int(numbers[-1]) if numbers else None


class ImageFolder:
    """One camera's frames as image files (``frame_ids`` are file numbers or sorted positions)."""

    kind = "images"

    def __init__(self, camera: Camera, folder: Path, match: str) -> None:
        self.camera, self.folder = camera, folder
        files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and not p.name.startswith("."))
        if not files:
            raise FootageError(f"camera '{camera.name}': {folder} holds no images ({', '.join(IMAGE_SUFFIXES)})")
        self._numbers = [_last_number(p.name) for p in files]
        numbers = self._numbers
        self.numbered = all(n is not None for n in numbers) and len(set(numbers)) == len(numbers)
        self.unnumbered = next((p for p, n in zip(files, numbers) if n is None or numbers.count(n) > 1), None)
        self.files, self.frame_ids, self.by_number = files, list(range(len(files))), False
        if match == "number":
            self.order_by_number()

    def order_by_number(self) -> None:
        """Frames in the order of the numbers in the file names, ``frame_ids`` those numbers."""
        if not self.numbered:
            raise FootageError(
                f"camera '{self.camera.name}': match=number but {self.unnumbered} has no frame number of its own"
            )
        order = sorted(range(len(self.files)), key=lambda i: self._numbers[i])
        self.frame_ids = [int(self._numbers[i]) for i in order]  # type: ignore[arg-type]
        self.files = [self.files[i] for i in order]
        self.by_number = True

    def __len__(self) -> int:
        return len(self.files)

    def describe(self, position: int) -> str:
        return str(self.files[position])

    def read(self, position: int) -> np.ndarray:
        """The image at ``position``, (H, W, 3) uint8 RGB; :class:`UnreadableFrame` if it cannot be read."""
        path = self.files[position]

        def unreadable(reason: str) -> UnreadableFrame:
            view = BadView(self.camera.name, str(path), reason)
            return UnreadableFrame(f"camera '{self.camera.name}': cannot read the image {path} ({reason})", view)

        try:
            data = np.fromfile(str(path), np.uint8)
        except OSError as exc:
            raise unreadable(f"{type(exc).__name__}: {exc.strerror or exc}") from None
        if path.suffix.lower() in (".jpg", ".jpeg") and data.size and _jpeg_truncated(data):
            raise unreadable("truncated: the JPEG ends before its end-of-image marker")
        image = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
        if image is None:
            raise unreadable("corrupt or not an image?" if data.size else "the file is empty")
        return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)

    def close(self) -> None:
        pass


class VideoFile:
    """One camera's frames as a video, read forward (skipped frames are grabbed, not decoded)."""

    kind = "video"
    by_number = False
    numbered = False

    def __init__(self, camera: Camera, path: Path) -> None:
        self.camera, self.path = camera, path
        self.capture = cv2.VideoCapture(str(path))
        if not self.capture.isOpened():
            raise FootageError(f"camera '{camera.name}': cannot open the video {path}")
        self.count = int(self.capture.get(cv2.CAP_PROP_FRAME_COUNT))
        if self.count <= 0:
            raise FootageError(f"camera '{camera.name}': the video {path} reports no frames")
        self.fps = float(self.capture.get(cv2.CAP_PROP_FPS) or 0.0)
        self.frame_ids = list(range(self.count))
        self.next = 0

    def __len__(self) -> int:
        return self.count

    def describe(self, position: int) -> str:
        return f"{self.path} frame {position}"

    def read(self, position: int) -> np.ndarray:
        if position < self.next:  # going back: seek (rare; frames are read in increasing order)
            self.capture.set(cv2.CAP_PROP_POS_FRAMES, position)
            self.next = position
        while self.next < position:
            if not self.capture.grab():
                reason = f"the video ends at frame {self.next}, before frame {position}"
                view = BadView(self.camera.name, self.describe(position), reason)
                raise UnreadableFrame(
                    f"camera '{self.camera.name}': {self.path} ends at frame {self.next}, before frame {position}", view
                )
            self.next += 1
        ok, image = self.capture.read()
        if not ok or image is None:
            view = BadView(self.camera.name, self.describe(position), "the frame does not decode")
            self.capture.set(cv2.CAP_PROP_POS_FRAMES, position + 1)  # past the bad frame
            self.next = position + 1
            raise UnreadableFrame(f"camera '{self.camera.name}': cannot decode {self.describe(position)}", view)
        self.next += 1
        return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)

    def close(self) -> None:
        self.capture.release()


Source = Union[ImageFolder, VideoFile]


@dataclass
class Footage:
    """The matched sources of a rig: rig frame ``i`` is position ``positions[c][i]`` of camera c."""

    cameras: List[Camera]
    sources: List[Source]
    positions: List[List[int]]
    frame_ids: List[int]  # the rig frame's number (the first camera's frame number or index)

    @property
    def num_frames(self) -> int:
        return len(self.frame_ids)

    @property
    def fps(self) -> Optional[float]:
        rates = [s.fps for s in self.sources if isinstance(s, VideoFile) and s.fps > 0]
        return rates[0] if rates else None

    def files(self, frame: int) -> Dict[str, str]:
        """Camera name -> the file (and frame) that rig frame ``frame`` reads."""
        return {c.name: s.describe(p[frame]) for c, s, p in zip(self.cameras, self.sources, self.positions)}

    def read(self, frame: int) -> List[np.ndarray]:
        """The V images of rig frame ``frame``, (H, W, 3) uint8 RGB at the calibrated size;
        :class:`UnreadableFrame` naming the first view that cannot be read."""
        images, bad = self.read_views(frame)
        if bad:
            raise bad[0]
        return images  # type: ignore[return-value]

    def read_views(self, frame: int) -> Tuple[List[Optional[np.ndarray]], List[UnreadableFrame]]:
        """Every view of rig frame ``frame`` that can be read: V images ((H, W, 3) uint8 RGB at
        the calibrated size, None for a view that cannot be read) and one
        :class:`UnreadableFrame` per such view (its ``view``: camera, file, reason)."""
        images: List[Optional[np.ndarray]] = []
        bad: List[UnreadableFrame] = []
        for cam, source, pos in zip(self.cameras, self.sources, self.positions):
            try:
                image: Optional[np.ndarray] = source.read(pos[frame])
            except UnreadableFrame as exc:
                image = None
                bad.append(exc)
            if image is not None and (image.shape[1], image.shape[0]) != cam.image_size:
                file = source.describe(pos[frame])
                size = f"{image.shape[1]}x{image.shape[0]}"
                view = BadView(cam.name, file, f"the image is {size} but the calibration says {cam.width}x{cam.height}")
                bad.append(
                    UnreadableFrame(
                        f"camera '{cam.name}': {file} is {size} but the calibration says {cam.width}x{cam.height}",
                        view,
                    )
                )
                image = None
            images.append(image)
        return images, bad

    def check(self) -> None:
        """Each camera's first readable frame has the calibrated size; a camera none of whose
        frames can be read is an error (a frame that cannot be read is otherwise a bad frame of
        the run, not an error here)."""
        for cam, source, pos in zip(self.cameras, self.sources, self.positions):
            first: Optional[UnreadableFrame] = None
            for p in pos:
                try:
                    image = source.read(p)
                except UnreadableFrame as exc:
                    first = first or exc
                    continue
                if (image.shape[1], image.shape[0]) != cam.image_size:
                    raise FootageError(
                        f"camera '{cam.name}': {source.describe(p)} is {image.shape[1]}x{image.shape[0]} but the "
                        f"calibration says {cam.width}x{cam.height}"
                    )
                break
            else:
                raise FootageError(
                    f"camera '{cam.name}': none of its {len(pos)} frames can be read; the first: {first}"
                )

    def close(self) -> None:
        for source in self.sources:
            source.close()


def _entries(root: Path) -> Dict[str, Path]:
    out: Dict[str, Path] = {}
    for p in sorted(root.iterdir()):
        if p.name.startswith("."):
            continue
        if p.is_dir():
            out.setdefault(p.name, p)
        elif p.suffix.lower() in VIDEO_SUFFIXES:
            if p.stem in out:
                raise FootageError(f"camera '{p.stem}': both {out[p.stem]} and {p} are in {root}; keep one")
            out[p.stem] = p
    return out


def open_footage(
    root: Union[str, Path],
    cameras: Sequence[Camera],
    match: str = "auto",
    offsets: Optional[Mapping[str, int]] = None,
    trim: bool = False,
    all_cameras: Optional[Sequence[str]] = None,
    mixed_fps: bool = False,
) -> Footage:
    """Match ``cameras`` to the image folders / videos in ``root`` and check their frames.

    Args:
        root: the input folder. cameras: the cameras to use, in order.
        match: ``auto``, ``sorted`` or ``number`` (image folders).
        offsets: camera name -> frame offset (default 0).
        trim: keep the frames every camera has instead of failing on different counts.
        all_cameras: every camera name of the calibration (entries of unused cameras are not
            errors); default the names of ``cameras``.
        mixed_fps: allow videos of different frame rates (paired frame by frame).
    """
    root = Path(root)
    if not root.is_dir():
        raise FootageError(f"input {root}: not a folder (one sub-folder of images or one video per camera)")
    if match not in ("auto", "sorted", "number"):
        raise FootageError(f"match={match}: use auto, sorted or number")
    entries = _entries(root)
    names = [c.name for c in cameras]
    known = set(all_cameras or names)
    unmatched = sorted(set(entries) - known)
    if unmatched:
        raise FootageError(
            f"input {root}: {', '.join(repr(str(entries[n])) for n in unmatched)} match(es) no camera of "
            f"the calibration (cameras: {', '.join(sorted(known))})"
        )
    missing = [n for n in names if n not in entries]
    if missing:
        raise FootageError(
            f"input {root}: no image folder or video for camera(s) {', '.join(missing)} (expected "
            f"{root}/<camera>/ or {root}/<camera>.mp4)"
        )
    offsets = dict(offsets or {})
    bad = sorted(set(offsets) - set(names))
    if bad:
        raise FootageError(f"offsets: unknown camera(s) {bad} (cameras: {', '.join(names)})")
    sources: List[Source] = []
    try:
        for cam in cameras:  # folders in sorted name order first; match decides below
            path = entries[cam.name]
            sources.append(ImageFolder(cam, path, "sorted") if path.is_dir() else VideoFile(cam, path))
        folders = [s for s in sources if isinstance(s, ImageFolder)]
        by_number = match == "number"
        if match == "auto" and folders:
            numbered = [f.camera.name for f in folders if f.numbered]
            plain = [f for f in folders if not f.numbered]
            if numbered and plain:
                raise FootageError(
                    f"camera '{plain[0].camera.name}': {plain[0].unnumbered} has no frame number of its own, while "
                    f"the files of {', '.join(numbered)} are numbered; rename or remove it, or give match=sorted "
                    "(every folder in sorted name order) or match=number"
                )
            by_number = bool(numbered) and len(folders) == len(sources)
        if by_number:
            for folder in folders:
                folder.order_by_number()
        rates = {c.name: s.fps for c, s in zip(cameras, sources) if isinstance(s, VideoFile) and s.fps > 0}
        if not mixed_fps and len({round(r, 3) for r in rates.values()}) > 1:
            raise FootageError(
                f"input {root}: the videos have different frame rates ("
                + ", ".join(f"{k}: {v:g} fps" for k, v in rates.items())
                + "); frames would be paired by index; convert them to one rate, or give mixed_fps=true"
            )
        # rig frame i is camera c's frame number (or index) i + offset_c: the frames all cameras have
        ids = [s.frame_ids for s in sources]  # each camera's frame numbers / indices, in order
        lookup = [{fid - int(offsets.get(c.name, 0)): i for i, fid in enumerate(f)} for c, f in zip(cameras, ids)]
        common = sorted(set.intersection(*(set(m) for m in lookup)))
        # a camera that started earlier (frames before the rig's first) is fine; any other frame
        # that not every camera has is a mismatch unless trim
        if common and not trim and any(sum(k >= common[0] for k in m) != len(common) for m in lookup):
            counts = {c.name: len(s) for c, s in zip(cameras, sources)}
            detail = f"{len(common)} frames are common to all"
            if offsets:
                detail += " after offsets " + ", ".join(f"{k} {v:+d}" for k, v in offsets.items())
            raise FootageError(_count_message(root, counts, detail))
        positions = [[m[f] for f in common] for m in lookup]
        frame_ids = [int(ids[0][p]) for p in positions[0]]  # the first camera's own frame numbers
        if not frame_ids:
            raise FootageError(f"input {root}: no frame is common to all cameras")
        footage = Footage(list(cameras), sources, positions, frame_ids)
        footage.check()  # sizes (and readability) of each camera's first readable frame, before anything is written
        return footage
    except Exception:
        for s in sources:
            s.close()
        raise


def _count_message(root: Path, counts: Mapping[str, int], detail: str) -> str:
    listed = ", ".join(f"{name}: {n}" for name, n in counts.items())
    return (
        f"input {root}: the cameras have different frame counts ({listed}; {detail}); give trim=true to use only "
        f"the frames all cameras have, or offsets={{camera: N}} to align them"
    )


def parse_frames(spec: Union[None, int, str, Sequence[int]], num_frames: int) -> List[int]:
    """Rig frame indices from ``START:STOP:STEP`` (Python slice rules; any part may be empty), a
    single index ``I`` (Python index rules: ``-1`` is the last frame; Hydra passes ``frames=3`` as
    an int), a list ``[start, stop, step]``, or None (all)."""
    if spec is None or spec == "":
        return list(range(num_frames))
    if isinstance(spec, bool):
        raise FootageError(f"frames={spec}: expected START:STOP:STEP or a frame index")
    single = isinstance(spec, int) or (isinstance(spec, str) and ":" not in spec)
    if single:
        try:
            index = int(spec)
        except ValueError:
            raise FootageError(f"frames={spec}: expected START:STOP:STEP or a frame index") from None
        if not -num_frames <= index < num_frames:
            raise FootageError(f"frames={spec}: no such frame; the rig has {num_frames} (0 to {num_frames - 1})")
        return [range(num_frames)[index]]
    if isinstance(spec, str):
        parts = spec.split(":")
        if len(parts) > 3:
            raise FootageError(f"frames={spec}: expected START:STOP:STEP")
        try:
            values = [int(p) if p.strip() else None for p in parts]
        except ValueError:
            raise FootageError(f"frames={spec}: expected integers in START:STOP:STEP") from None
    else:
        values = [None if v is None else int(v) for v in spec]
    step = values[2] if len(values) > 2 else None
    if step is not None and step <= 0:
        raise FootageError(f"frames={spec}: the step must be positive")
    chosen = list(range(num_frames))[slice(*values)]
    if not chosen:
        raise FootageError(f"frames={spec}: selects no frame of the {num_frames}")
    return chosen
