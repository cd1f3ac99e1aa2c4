"""Image sources for offline tools: image files, folders, video files, webcams, ROS bags.

``open_sources(["a.png", "shots/", "run.mp4", "0"])`` checks every argument up front (a
missing path is a MarkerServoError naming it) and ``iter_frames`` then yields, in order,
a ``Frame`` for every decoded image and an ``Unreadable`` for every one that could not be
decoded, so a caller can report it and carry on. ROS 1 ``.bag`` files and rosbag2
folders / ``.db3`` / ``.mcap`` files are read through ``markerservo.ros.bags`` (rosbags,
no rclpy), one image topic each (``open_sources(specs, topic="/camera/image_raw")``; the
only image topic when none is given).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.errors import MarkerServoError

IMAGE_EXTENSIONS = frozenset(
    [
        ".png",
        ".jpg",
        ".jpeg",
        ".bmp",
        ".tif",
        ".tiff",
        ".pgm",
        ".ppm",
        ".pnm",
        ".pbm",
        ".webp",
        ".jp2",
        ".exr",
        ".hdr",
        ".pfm",
    ]
)
VIDEO_EXTENSIONS = frozenset(
    [".mp4", ".avi", ".mkv", ".mov", ".webm", ".m4v", ".mpg", ".mpeg", ".wmv"]
)

# ANYDEPTH keeps 16-bit PNGs 16-bit, ANYCOLOR keeps gray gray; unlike IMREAD_UNCHANGED
# this still applies the EXIF orientation of phone photos (alpha is dropped, not needed).
_IMREAD_FLAGS = cv2.IMREAD_ANYDEPTH | cv2.IMREAD_ANYCOLOR


@dataclass(frozen=True, eq=False)
class Frame:
    """One decoded image. ``source`` is the file path or webcam index it came from,
    ``index`` the frame number within that source (0 for a still image), ``stamp`` the
    time in seconds from the start of a video (None for stills)."""

    image: NDArray[Any]
    source: str | int
    index: int
    stamp: float | None = None

    @property
    def name(self) -> str:
        """A file name for this frame's outputs: the image's own, or stem_000123.png."""
        if isinstance(self.source, int):
            return f"camera{self.source}_{self.index:06d}.png"
        p = Path(self.source)
        if p.suffix.lower() in IMAGE_EXTENSIONS and self.stamp is None:
            return p.name
        return f"{p.stem}_{self.index:06d}.png"


@dataclass(frozen=True)
class Unreadable:
    """A file or frame that could not be decoded, and why."""

    source: str | int
    index: int
    reason: str


@dataclass(frozen=True)
class Source:
    """One SOURCE argument resolved: kind is 'image', 'video', 'webcam' or 'bag'
    (``topic``: the bag's image topic, ``count`` its messages, ``bag_fps`` their rate)."""

    kind: str
    target: str | int
    topic: str | None = None
    count: int | None = None
    bag_fps: float | None = None

    @property
    def frame_count(self) -> int | None:
        """Frames this source will give (None when unknown: webcams, odd containers)."""
        if self.kind == "image":
            return 1
        if self.kind == "bag":
            return self.count
        if self.kind == "webcam":
            return None
        cap = cv2.VideoCapture(str(self.target), cv2.CAP_FFMPEG)
        try:
            n = cap.get(cv2.CAP_PROP_FRAME_COUNT) if cap.isOpened() else 0.0
        finally:
            cap.release()
        return int(n) if math.isfinite(n) and n > 0 else None

    @property
    def fps(self) -> float | None:
        if self.kind == "image":
            return None
        if self.kind == "bag":
            return self.bag_fps
        cap = _capture(self.target)
        try:
            f = cap.get(cv2.CAP_PROP_FPS) if cap.isOpened() else 0.0
        finally:
            cap.release()
        return float(f) if math.isfinite(f) and f > 0 else None


def _capture(target: str | int) -> cv2.VideoCapture:
    if isinstance(target, int):
        return cv2.VideoCapture(target)
    # FFmpeg explicitly: the default would let CV_IMAGES treat 'x_%02d.png' as a pattern.
    return cv2.VideoCapture(target, cv2.CAP_FFMPEG)


def _is_file_source(p: Path) -> bool:
    ext = p.suffix.lower()
    return ext in IMAGE_EXTENSIONS or ext in VIDEO_EXTENSIONS


def _bag(p: Path, topic: str | None) -> Source:
    from markerservo.ros.bags import select_topic

    t = select_topic(p, topic)
    return Source("bag", str(p), t.topic, t.count, t.fps)


def resolve(spec: str, topic: str | None = None) -> list[Source]:
    """One SOURCE argument -> the sources it names (a directory gives its files by name;
    a bag its image ``topic``)."""
    if spec.strip().isdigit():
        return [Source("webcam", int(spec))]
    from markerservo.ros.bags import is_bag  # no rclpy: rosbags only when a bag is read

    p = Path(spec)
    if is_bag(p):
        return [_bag(p, topic)]
    if p.is_dir():
        files = sorted(
            (f for f in p.iterdir() if f.is_file() and not f.name.startswith(".")),
            key=lambda f: f.name,
        )
        return [
            Source("video" if f.suffix.lower() in VIDEO_EXTENSIONS else "image", str(f))
            for f in files
            if _is_file_source(f)
        ]
    if p.is_file():
        kind = "video" if p.suffix.lower() in VIDEO_EXTENSIONS else "image"
        return [Source(kind, str(p))]
    if p.exists():
        raise MarkerServoError(f"{spec} is neither a file nor a directory")
    raise MarkerServoError(
        f"no such file or directory: {spec} (give image files, a folder, a video or a webcam index)"
    )


def open_sources(specs: Sequence[str], topic: str | None = None) -> list[Source]:
    """Resolve every SOURCE argument before reading anything, so a typo fails fast.

    ``topic`` is the image topic of the bags among them (it is an error without a bag).
    """
    if not specs:
        raise MarkerServoError("give at least one SOURCE: image files, a folder, a video or 0")
    out: list[Source] = []
    for spec in specs:
        found = resolve(spec, topic)
        if not found:
            raise MarkerServoError(f"folder {spec} has no image or video files")
        out.extend(found)
    if topic is not None and not any(s.kind == "bag" for s in out):
        raise MarkerServoError("--topic is for ROS bags, and no SOURCE is a bag")
    return out


def total_frames(sources: Sequence[Source]) -> int | None:
    """Frames all sources will give, or None when any of them cannot tell."""
    total = 0
    for s in sources:
        n = s.frame_count
        if n is None:
            return None
        total += n
    return total


def read_image(path: str | Path) -> NDArray[Any] | None:
    """cv2.imread that never raises: None when the file is not a decodable image."""
    try:
        img = cv2.imread(str(path), _IMREAD_FLAGS)
    except cv2.error:
        return None
    if img is None or img.size == 0:
        return None
    return np.asarray(img)


def _video_frames(target: str | int, max_frames: int | None) -> Iterator[Frame | Unreadable]:
    cap = _capture(target)
    if not cap.isOpened():
        what = f"webcam {target}" if isinstance(target, int) else f"{target}"
        yield Unreadable(target, 0, f"cannot open {what} as a video or camera")
        return
    try:
        fps = cap.get(cv2.CAP_PROP_FPS)
        i = 0
        while max_frames is None or i < max_frames:
            ok, img = cap.read()
            if not ok or img is None:
                if i == 0:
                    yield Unreadable(target, 0, "no frame could be decoded")
                break
            ms = cap.get(cv2.CAP_PROP_POS_MSEC)
            if isinstance(target, int) or not math.isfinite(ms) or ms < 0:
                stamp = i / fps if fps and math.isfinite(fps) and fps > 0 else float(i)
            else:
                stamp = ms / 1000.0
            yield Frame(np.asarray(img), target, i, stamp)
            i += 1
    finally:
        cap.release()


def _bag_frames(source: Source, max_frames: int | None) -> Iterator[Frame | Unreadable]:
    from markerservo.ros.bags import iter_bag_images

    assert source.topic is not None
    for i, stamp, img, error in iter_bag_images(str(source.target), source.topic, max_frames):
        if img is None:
            yield Unreadable(source.target, i, error)
        else:
            yield Frame(img, source.target, i, stamp)


def iter_source(source: Source, max_frames: int | None = None) -> Iterator[Frame | Unreadable]:
    """Frames of one source. A file that is no image is tried as a video before giving up.

    A bag's frames carry the image header stamp (ROS time, s) as ``stamp``.
    """
    if source.kind == "bag":
        yield from _bag_frames(source, max_frames)
        return
    if source.kind == "image":
        img = read_image(str(source.target))
        if img is not None:
            yield Frame(img, source.target, 0)
            return
        cap = _capture(source.target)
        is_video = cap.isOpened() and cap.get(cv2.CAP_PROP_FRAME_COUNT) > 1
        cap.release()
        if not is_video:
            yield Unreadable(source.target, 0, "not a decodable image or video")
            return
    yield from _video_frames(source.target, max_frames)


def iter_frames(
    sources: Sequence[Source], max_frames: int | None = None
) -> Iterator[Frame | Unreadable]:
    """All frames of all sources in order; ``max_frames`` caps each video/webcam."""
    for s in sources:
        yield from iter_source(s, max_frames)
