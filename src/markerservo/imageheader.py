"""The size an image file claims, read from its header before anything is decoded.

Why: a few hundred bytes can claim 60000x60000 pixels (a decompression bomb); OpenCV's own
limit is 1 Gpixel, gigabytes once decoded. ``sources.read_image`` refuses such a file
before decoding it. Every format this OpenCV decodes (it picks the decoder by signature,
not by extension) is covered; ``None`` means no known header, and then the decoder finds
nothing to decode either.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass
from typing import BinaryIO


@dataclass(frozen=True)
class Header:
    """``width`` x ``height`` pixels, ``bytes_per_pixel`` once decoded (as ``read_image``
    decodes: at most 3 channels, 16-bit kept, float as float32/64)."""

    width: int
    height: int
    bytes_per_pixel: int

    @property
    def pixels(self) -> int:
        return self.width * self.height


def read_header(f: BinaryIO) -> Header | None:
    """The header of the image in ``f`` (at its start), or None for no known format."""
    head = f.read(64)
    if head.startswith(b"\x89PNG\r\n\x1a\n"):
        return _png(head)
    if head.startswith(b"\xff\xd8"):
        return _jpeg(f)
    if head[:4] in (b"II*\x00", b"MM\x00*"):
        return _tiff(f, head)
    if head.startswith(b"BM"):
        return _bmp(head)
    if head[:4] == b"RIFF" and head[8:12] == b"WEBP":
        return _webp(head)
    if head[:6] in (b"GIF87a", b"GIF89a") and len(head) >= 10:
        w, h = struct.unpack("<HH", head[6:10])
        return Header(w, h, 3)
    if head.startswith(b"\x59\xa6\x6a\x95") and len(head) >= 16:  # Sun raster
        w, h = struct.unpack(">II", head[4:12])
        return Header(w, h, 3)
    if head.startswith((b"#?RADIANCE", b"#?RGBE")):
        return _hdr(f)
    if head[:1] == b"P" and head[1:2] in b"1234567fF":
        return _netpbm(f)
    if head[4:8] == b"ftyp":  # AVIF (an ISO media file with an image item)
        return _avif(f)
    if head.startswith(b"\x00\x00\x00\x0cjP  \r\n\x87\n") or head.startswith(b"\xff\x4f\xff\x51"):
        return _jpeg2000(f)
    return None


def _png(head: bytes) -> Header | None:
    if len(head) < 26 or head[12:16] != b"IHDR":
        return None
    w, h, depth, colour = struct.unpack(">IIBB", head[16:26])
    channels = 3 if colour in (2, 3, 6) else 1
    return Header(w, h, channels * (2 if depth == 16 else 1))


# SOF0..SOF15 carry the frame size, except DHT (C4), JPG (C8) and DAC (CC)
_SOF = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}


def _jpeg(f: BinaryIO) -> Header | None:
    f.seek(2)
    while True:  # walk the segments up to the first frame header, skipping APPn (EXIF ...)
        b = f.read(1)
        while b == b"\xff":
            b = f.read(1)
        if not b:
            return None
        marker = b[0]
        if marker in (0x01, *range(0xD0, 0xD8)):  # stand-alone markers
            continue
        data = f.read(2)
        if len(data) < 2:
            return None
        (length,) = struct.unpack(">H", data)
        if marker in _SOF:
            seg = f.read(6)
            if len(seg) < 6:
                return None
            bits, h, w, comps = struct.unpack(">BHHB", seg)
            return Header(w, h, (1 if comps == 1 else 3) * (2 if bits > 8 else 1))
        if marker == 0xDA or length < 2:  # scan data before a frame header: not a JPEG
            return None
        f.seek(length - 2, 1)
        nxt = f.read(1)
        if nxt != b"\xff":
            return None


def _tiff(f: BinaryIO, head: bytes) -> Header | None:
    e = "<" if head[:2] == b"II" else ">"
    big = head[2:4] in (b"+\x00", b"\x00+")  # BigTIFF: 8-byte counts and offsets
    word = "Q" if big else "I"
    (ifd,) = struct.unpack(e + word, head[8:16] if big else head[4:8])
    f.seek(ifd)
    data = f.read(8 if big else 2)
    if len(data) < (8 if big else 2):
        return None
    (n,) = struct.unpack(e + ("Q" if big else "H"), data)
    values: dict[int, int] = {}
    bits_at: int | None = None  # BitsPerSample of several channels lies elsewhere
    for _ in range(min(n, 512)):
        entry = f.read(20 if big else 12)
        if len(entry) < (20 if big else 12):
            break
        tag, typ = struct.unpack(e + "HH", entry[:4])
        count, field = (entry[4:12], entry[12:]) if big else (entry[4:8], entry[8:])
        (k,) = struct.unpack(e + word, count)
        if typ == 3 and 2 * k <= len(field):  # SHORT(s) inline: the first is enough
            values[tag] = struct.unpack(e + "H", field[:2])[0]
        elif typ == 4 and 4 * k <= len(field):  # LONG inline
            values[tag] = struct.unpack(e + "I", field[:4])[0]
        elif tag == 258 and typ == 3:
            bits_at = struct.unpack(e + word, field)[0]
    if 256 not in values or 257 not in values:
        return None
    if bits_at is not None:
        f.seek(bits_at)
        first = f.read(2)
        values[258] = struct.unpack(e + "H", first)[0] if len(first) == 2 else 64
    channels = min(3, max(1, values.get(277, 1)))
    bits = max(1, min(64, values.get(258, 8)))
    return Header(values[256], values[257], channels * -(-bits // 8))


def _bmp(head: bytes) -> Header | None:
    if len(head) < 26:
        return None
    (size,) = struct.unpack("<I", head[14:18])
    if size == 12:  # OS/2 core header
        w, h = struct.unpack("<HH", head[18:22])
    else:
        w, h = struct.unpack("<ii", head[18:26])
    return Header(abs(w), abs(h), 3)


def _webp(head: bytes) -> Header | None:
    chunk = head[12:16]
    if chunk == b"VP8 " and len(head) >= 30:
        w, h = struct.unpack("<HH", head[26:30])
        return Header(w & 0x3FFF, h & 0x3FFF, 3)
    if chunk == b"VP8L" and len(head) >= 25:
        (bits,) = struct.unpack("<I", head[21:25])
        return Header((bits & 0x3FFF) + 1, ((bits >> 14) & 0x3FFF) + 1, 3)
    if chunk == b"VP8X" and len(head) >= 30:
        w = int.from_bytes(head[24:27], "little") + 1
        h = int.from_bytes(head[27:30], "little") + 1
        return Header(w, h, 3)
    return None


def _hdr(f: BinaryIO) -> Header | None:
    f.seek(0)
    head = f.read(4096)
    m = re.search(rb"\n\n([-+][XY]) (\d{1,10}) ([-+][XY]) (\d{1,10})", head)
    if m is None:
        return None
    first, second = int(m.group(2)), int(m.group(4))
    # "-Y 480 +X 640": rows first; "+X 640 -Y 480" (rotated): columns first
    w, h = (second, first) if m.group(1).endswith(b"Y") else (first, second)
    return Header(w, h, 12)


def _netpbm(f: BinaryIO) -> Header | None:
    f.seek(0)
    head = f.read(4096)
    kind = head[1:2]
    if kind == b"7":  # PAM: "WIDTH 640\nHEIGHT 480\nDEPTH 3\nMAXVAL 255\n"
        fields = dict(re.findall(rb"(WIDTH|HEIGHT|DEPTH|MAXVAL)\s+(\d{1,10})", head))
        if b"WIDTH" not in fields or b"HEIGHT" not in fields:
            return None
        channels = min(3, int(fields.get(b"DEPTH", b"1")))
        deep = int(fields.get(b"MAXVAL", b"255")) > 255
        return Header(int(fields[b"WIDTH"]), int(fields[b"HEIGHT"]), channels * (1 + deep))
    text = re.sub(rb"#[^\n]*", b" ", head[2:])  # comments may sit between the numbers
    nums = re.findall(rb"[-+]?\d+(?:\.\d*)?", text)
    if len(nums) < 2:
        return None
    w, h = int(float(nums[0])), int(float(nums[1]))
    if kind in b"fF":  # PFM: float32, "PF" colour, "Pf" grey
        return Header(w, h, 12 if kind == b"F" else 4)
    deep = len(nums) > 2 and kind not in b"14" and float(nums[2]) > 255
    return Header(w, h, (3 if kind in b"36" else 1) * (1 + deep))


def _avif(f: BinaryIO) -> Header | None:
    f.seek(0)
    head = f.read(1 << 16)
    at = head.find(b"ispe")  # the image spatial extents property: version/flags, w, h
    if at < 0 or len(head) < at + 16:
        return None
    w, h = struct.unpack(">II", head[at + 8 : at + 16])
    return Header(w, h, 6)


def _jpeg2000(f: BinaryIO) -> Header | None:
    f.seek(0)
    head = f.read(1 << 16)
    at = head.find(b"ihdr")  # JP2 box: height, width, components, bits
    if at >= 0 and len(head) >= at + 15:
        h, w, comps, bpc = struct.unpack(">IIHB", head[at + 4 : at + 15])
        return Header(w, h, min(3, max(1, comps)) * (2 if (bpc & 0x7F) >= 8 else 1))
    at = head.find(b"\xff\x51")  # codestream SIZ: Lsiz Rsiz Xsiz Ysiz XOsiz YOsiz
    if at >= 0 and len(head) >= at + 22:
        xs, ys, xo, yo = struct.unpack(">IIII", head[at + 6 : at + 22])
        return Header(max(0, xs - xo), max(0, ys - yo), 6)
    return None
