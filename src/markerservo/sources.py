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
import re
import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.errors import DetectionError, MarkerServoError
from markerservo.imageheader import Header, read_header
from markerservo.quiet import captured_stderr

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

# What one image may claim before it is decoded: detection needs about 8 bytes a pixel on
# top of the decoded image, and a case must stay under 1 GB (a 48 Mpixel photo peaks at
# 480 MB); 40 Mpixel is more than an 8K video frame (33 Mpixel).
MAX_PIXELS = 40_000_000
MAX_DECODED_BYTES = 256 << 20  # 40 Mpixel of 16-bit RGB; float RGB stops at 22 Mpixel


@dataclass(frozen=True, eq=False)
class Frame:
    """One decoded image. ``source`` is the file path or webcam index it came from,
    ``index`` the frame number within that source (0 for a still image), ``stamp`` the
    time in seconds from the start of a video (None for stills)."""

    image: NDArray[Any]
    source: str | int
    index: int
    stamp: float | None = None
    warning: str | None = None  # read, but damaged: what the decoder said about it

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
        n = _probe(str(self.target), cv2.CAP_PROP_FRAME_COUNT)
        return int(n) if math.isfinite(n) and n > 0 else None

    @property
    def fps(self) -> float | None:
        if self.kind == "image":
            return None
        if self.kind == "bag":
            return self.bag_fps
        f = _probe(self.target, cv2.CAP_PROP_FPS)
        return float(f) if math.isfinite(f) and f > 0 else None


def _open(target: str | int) -> cv2.VideoCapture:
    if isinstance(target, int):
        return cv2.VideoCapture(target)
    # FFmpeg explicitly: the default would let CV_IMAGES take 'x_%02d.png' as a pattern
    return cv2.VideoCapture(target, cv2.CAP_FFMPEG)


def _probe(target: str | int, prop: int) -> float:
    """One property of a video (0 when it cannot be opened); FFmpeg's words go unheard."""
    with captured_stderr():  # FFmpeg may speak when opening, asking or closing
        cap = _open(target)
        try:
            return float(cap.get(prop)) if cap.isOpened() else 0.0
        finally:
            cap.release()


def _release(cap: cv2.VideoCapture) -> None:
    with captured_stderr():
        cap.release()


def _read(cap: cv2.VideoCapture) -> tuple[NDArray[Any] | None, list[str]]:
    """The next frame (None at the end or when it cannot be decoded) and FFmpeg's words."""
    with captured_stderr() as said:
        ok, img = cap.read()
    return (np.asarray(img) if ok and img is not None else None), said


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


def check_image_size(path: str | Path) -> Header | None:
    """The header of the image file (None: no known format), or a DetectionError when it
    claims more than this command can hold in memory: checked before decoding a byte."""
    try:
        with open(path, "rb") as f:
            head = read_header(f)
    except (OSError, struct.error, ValueError):
        return None  # no readable header: the decoder will not find one either
    if head is None:
        return None
    mpix = head.pixels / 1e6
    if head.pixels > MAX_PIXELS:
        raise DetectionError(
            f"{path}: the image claims {head.width}x{head.height} pixels ({mpix:.0f} Mpixel), "
            f"more than the {MAX_PIXELS / 1e6:.0f} Mpixel detect reads; scale it down first"
        )
    if head.pixels * head.bytes_per_pixel > MAX_DECODED_BYTES:
        raise DetectionError(
            f"{path}: the {head.width}x{head.height} image would take "
            f"{head.pixels * head.bytes_per_pixel / 2**20:.0f} MiB decoded, more than the "
            f"{MAX_DECODED_BYTES >> 20} MiB detect allows; convert it to 8-bit or scale it down"
        )
    return head


def decode_image(path: str | Path) -> tuple[NDArray[Any] | None, list[str]]:
    """cv2.imread that never raises for a bad file: (image or None when it is no decodable
    image, what the decoder printed about it). An image too big to hold is refused before
    decoding (DetectionError, see ``check_image_size``)."""
    head = check_image_size(path)
    with captured_stderr() as said:  # libjpeg prints "Corrupt JPEG data" to fd 2 itself
        img = _imread(path, _IMREAD_FLAGS)
        if img is None and head is not None:
            # OpenCV 5.1 reads no 4-channel 32-bit TIFF with ANYCOLOR, but does UNCHANGED
            img = _imread(path, cv2.IMREAD_UNCHANGED)
    if img is None or img.size == 0:
        return None, said
    return np.asarray(img), said


def _imread(path: str | Path, flags: int) -> NDArray[Any] | None:
    try:
        img = cv2.imread(str(path), flags)
    except (cv2.error, MemoryError):
        return None
    return None if img is None else np.asarray(img)


def read_image(path: str | Path) -> NDArray[Any] | None:
    """The decoded image, or None when the file is not a decodable image (an image too big
    to hold raises DetectionError instead)."""
    return decode_image(path)[0]


def to_detectable(image: NDArray[Any]) -> NDArray[Any]:
    """An image of any depth -> uint8 (uint16 is kept: detection takes its top 8 bits),
    grey, BGR or BGRA. Float and signed data are scaled by their range, since their values
    mean nothing fixed (a float image in 0..1 is taken as 0..255); NaN and inf pixels
    become the darkest and the brightest finite value, without numpy warnings. An image
    with no finite pixel at all is a DetectionError."""
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] in (1, 2):  # grey (+ alpha)
        img = img[:, :, 0]
    elif img.ndim == 3 and img.shape[2] > 4:  # multi-sample TIFF: the first three as BGR
        img = img[:, :, :3]
    if img.dtype in (np.uint8, np.uint16):
        return np.ascontiguousarray(img)
    if img.dtype == np.bool_:
        return img.astype(np.uint8) * np.uint8(255)
    if img.dtype.kind in "iu":
        low, high = int(img.min()), int(img.max())
        if low >= 0 and high <= 255:
            return img.astype(np.uint8)
        return _stretch(img.astype(np.float64), float(low), float(high))
    if img.dtype.kind != "f":
        raise DetectionError(f"cannot read pixels of type {img.dtype} as an image")
    img = img.astype(np.float32) if img.dtype.itemsize < 4 else img
    finite = np.isfinite(img)
    # min/max over the finite pixels without copying them out (memory: see MAX_DECODED_BYTES)
    lo = float(np.min(img, where=finite, initial=np.inf))
    hi = float(np.max(img, where=finite, initial=-np.inf))
    if lo > hi:
        raise DetectionError("the image has no finite pixel value (all NaN or infinite)")
    half = np.multiply(img, 0.5, dtype=img.dtype)  # halves: hi - lo may overflow float64
    if not finite.all():  # NaN and -inf -> the darkest finite value, +inf -> the brightest
        np.copyto(half, lo / 2, where=~finite)
        np.copyto(half, hi / 2, where=np.isposinf(img))
    if lo >= 0.0 and hi <= 1.0:
        lo, hi = 0.0, 1.0
    return _stretch_halves(half, lo, hi)


def _stretch(img: NDArray[Any], lo: float, hi: float) -> NDArray[np.uint8]:
    """Map lo..hi linearly onto 0..255 (``img`` is not changed)."""
    return _stretch_halves(np.multiply(img, 0.5), lo, hi)


def _stretch_halves(half: NDArray[Any], lo: float, hi: float) -> NDArray[np.uint8]:
    """``half`` (the image / 2, overwritten in place: one buffer, not one per step) with
    lo..hi mapped onto 0..255, rounded."""
    span = hi / 2 - lo / 2
    if span <= 0:
        return np.zeros(half.shape, np.uint8)
    half -= lo / 2
    half *= 255.0 / span
    half += 0.5
    np.clip(half, 0, 255, out=half)
    return half.astype(np.uint8)


def _video_frames(target: str | int, max_frames: int | None) -> Iterator[Frame | Unreadable]:
    # not one capture around it all: the caller prints between frames, and must be heard
    with captured_stderr() as said:
        cap = _open(target)
        opened = cap.isOpened()
        w, h = cap.get(cv2.CAP_PROP_FRAME_WIDTH), cap.get(cv2.CAP_PROP_FRAME_HEIGHT)
        fps = cap.get(cv2.CAP_PROP_FPS)
        advertised = cap.get(cv2.CAP_PROP_FRAME_COUNT) if not isinstance(target, int) else 0.0
    if not opened:
        _release(cap)
        if isinstance(target, int):
            reason = "there is no such camera, or another program is using it"
        else:
            why = _what_decoder_said(said) or "not a video, or its header is damaged"
            reason = f"it cannot be opened as a video ({why})"
        yield Unreadable(target, 0, reason)
        return
    try:
        if math.isfinite(w * h) and w * h > MAX_PIXELS:
            yield Unreadable(
                target, 0, f"its frames of {w:.0f}x{h:.0f} pixels are more than the "
                f"{MAX_PIXELS / 1e6:.0f} Mpixel detect reads; scale the video down first",
            )  # fmt: skip
            return
        i = 0
        damaged = False  # said once per video: a damaged stream says it at every frame
        while max_frames is None or i < max_frames:
            img, said = _read(cap)
            words = f" ({_what_decoder_said(said)})" if said else ""
            if img is None:
                if i == 0:
                    yield Unreadable(target, 0, f"not one of its frames could be decoded{words}")
                elif math.isfinite(advertised) and i < advertised:
                    # a truncated or damaged file: FFmpeg just stops, so say it here
                    yield Unreadable(
                        target, i, f"the video stopped decoding after {i} of the "
                        f"{advertised:.0f} frames it advertises (truncated or damaged){words}",
                    )  # fmt: skip
                break
            warning = None
            if said and not damaged:
                damaged = True
                warning = f"damaged video data, decoded with errors{words}"
            with captured_stderr():
                ms = cap.get(cv2.CAP_PROP_POS_MSEC)
            if isinstance(target, int) or not math.isfinite(ms) or ms < 0:
                stamp = i / fps if fps and math.isfinite(fps) and fps > 0 else float(i)
            else:
                stamp = ms / 1000.0
            yield Frame(img, target, i, stamp, warning)
            i += 1
    finally:
        _release(cap)


def _bag_frames(source: Source, max_frames: int | None) -> Iterator[Frame | Unreadable]:
    from markerservo.ros.bags import iter_bag_images

    assert source.topic is not None
    for i, stamp, img, error in iter_bag_images(str(source.target), source.topic, max_frames):
        if img is None:
            yield Unreadable(source.target, i, error)
        else:
            yield Frame(img, source.target, i, stamp)


# The decoders' own words, retold: their prefixes name libraries, not what is wrong.
_DECODER_WORDS = (
    ("Premature end of JPEG file", "the file ends early, truncated"),
    ("Invalid data found when processing input", "invalid data"),
    ("Corrupt JPEG data: ", "corrupt data: "),
    ("libpng error: ", ""),
    ("libpng warning: ", ""),
)


_FFMPEG_PREFIX = re.compile(r"^\[(?:OPENCV:FFMPEG:\d+|[^]]* @ 0x[0-9a-f]+)\]\s*")
# OpenCV's own log (when ``quiet_libraries`` was not called): about OpenCV, not the file
_OPENCV_LOG = re.compile(r"^\[ ?(?:WARN|ERROR|INFO|DEBUG|VERBOSE)[: ]")


def _what_decoder_said(said: list[str]) -> str:
    out: list[str] = []
    for line in said[:8]:
        if _OPENCV_LOG.match(line):
            continue
        line = _FFMPEG_PREFIX.sub("", line)
        for theirs, ours in _DECODER_WORDS:
            line = line.replace(theirs, ours)
        if line and line not in out:
            out.append(line[:120])
    return "; ".join(out)


def _still(path: str) -> Frame | Unreadable | None:
    """The one frame of an image file; None when it is no image (it may be a video)."""
    try:
        img, said = decode_image(path)
        if img is None:
            if said:
                return Unreadable(path, 0, f"not a decodable image ({_what_decoder_said(said)})")
            return None
        img = to_detectable(img)
    except DetectionError as exc:
        return Unreadable(path, 0, str(exc).removeprefix(f"{path}: "))
    damaged = f"damaged image, read as far as it goes ({_what_decoder_said(said)})"
    return Frame(img, path, 0, warning=damaged if said else None)


def iter_source(source: Source, max_frames: int | None = None) -> Iterator[Frame | Unreadable]:
    """Frames of one source. A file that is no image is tried as a video before giving up.

    A bag's frames carry the image header stamp (ROS time, s) as ``stamp``.
    """
    if source.kind == "bag":
        yield from _bag_frames(source, max_frames)
        return
    if source.kind == "image":
        still = _still(str(source.target))
        if still is not None:
            yield still
            return
        if not _probe(source.target, cv2.CAP_PROP_FRAME_COUNT) > 1:  # NaN: not a video
            yield Unreadable(source.target, 0, "not a decodable image or video")
            return
    yield from _video_frames(source.target, max_frames)


def iter_frames(
    sources: Sequence[Source], max_frames: int | None = None
) -> Iterator[Frame | Unreadable]:
    """All frames of all sources in order; ``max_frames`` caps each video/webcam."""
    for s in sources:
        yield from iter_source(s, max_frames)
