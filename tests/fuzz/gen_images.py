"""Fuzz corpus for ``markerservo detect`` on still images (issue 13).

Valid files of every format this OpenCV writes, in many depths and channel counts, each
with a rendered marker; the same files truncated, with bytes flipped, or replaced by
garbage; empty files, folders named like images, headers that claim 60000x60000 pixels;
batches that mix good and bad inputs; outputs that cannot be written and a calibration
of another size. Everything is written under ``root`` and follows from ``seed``.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import cv2
import numpy as np

from tests.fuzz.harness import Case

# extension -> what cv2.imwrite takes there (dtype names, channel counts)
FORMATS: dict[str, tuple[tuple[str, ...], tuple[int, ...]]] = {
    ".png": (("uint8", "uint16"), (1, 3, 4)),
    ".jpg": (("uint8",), (1, 3)),
    ".tiff": (("uint8", "uint16", "int16", "int32", "float32", "float64"), (1, 3, 4)),
    ".tif": (("uint8", "float32"), (1, 3)),
    ".bmp": (("uint8",), (1, 3, 4)),
    ".pfm": (("float32",), (1, 3)),
    ".hdr": (("float32",), (3,)),
    ".webp": (("uint8",), (3, 4)),
    ".jp2": (("uint8", "uint16"), (1, 3)),
    ".ppm": (("uint8", "uint16"), (3,)),
    ".pgm": (("uint8", "uint16"), (1,)),
    ".pbm": (("uint8",), (1,)),
}


def marker_image(rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    """A grey uint8 image (h, w) with one 5X5_250 marker in a white quiet zone."""
    h, w = size
    img = np.full((h, w), int(rng.integers(150, 256)), np.uint8)
    side = min(h, w) - 16
    if side >= 28:
        d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_250)
        m = cv2.aruco.generateImageMarker(d, int(rng.integers(0, 250)), side)
        y, x = (h - side) // 2, (w - side) // 2
        img[y : y + side, x : x + side] = np.where(m > 0, img[0, 0], 0)
    return img


def convert(gray: np.ndarray, dtype: str, channels: int, rng: np.random.Generator) -> np.ndarray:
    """The marker image in ``dtype`` with ``channels``; floats get odd ranges, NaN, inf."""
    img = gray if channels == 1 else cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)
    if channels == 4:
        img = np.dstack([img, np.full(gray.shape, 255, np.uint8)])
    x = img.astype(np.float64) / 255.0
    if dtype == "uint8":
        return img
    if dtype == "uint16":
        scale = [65535, 4095, 1023][int(rng.integers(0, 3))]  # full 16-bit, 12-bit, 10-bit
        return (x * scale).astype(np.uint16)
    if dtype in ("int16", "int32"):
        lo, hi = [(0, 255), (-32768, 32767), (-500, 200)][int(rng.integers(0, 3))]
        return (lo + x * (hi - lo)).astype(dtype)
    lo, hi = [(0.0, 1.0), (-3.0, 1e4), (0.0, 1e30)][int(rng.integers(0, 3))]
    out = (lo + x * (hi - lo)).astype(dtype)
    if rng.random() < 0.4:  # a few NaN and inf pixels, as a bad HDR merge leaves them
        flat = out.reshape(-1)
        k = max(1, flat.size // 50)
        flat[rng.integers(0, flat.size, k)] = np.nan
        flat[rng.integers(0, flat.size, k)] = np.inf
        flat[rng.integers(0, flat.size, k)] = -np.inf
    if rng.random() < 0.05:
        out[...] = np.nan  # nothing finite at all
    return out


def png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def bomb_png(w: int, h: int, colour: int = 2) -> bytes:
    """A valid PNG signature and IHDR (CRC right) claiming w x h, a little zlib data."""
    ihdr = struct.pack(">IIBBBBB", w, h, 8, colour, 0, 0, 0)
    idat = zlib.compress(b"\0" * (1 << 20), 9)
    sig = b"\x89PNG\r\n\x1a\n"
    return sig + png_chunk(b"IHDR", ihdr) + png_chunk(b"IDAT", idat) + png_chunk(b"IEND", b"")


def bomb_headers(n: int) -> dict[str, bytes]:
    """Headers of each format claiming n x n pixels (n > the 40 Mpixel limit)."""
    tiff = struct.pack("<2sHI", b"II", 42, 8) + struct.pack("<H", 4)
    for tag, value in ((256, n), (257, n), (258, 8), (277, 1)):
        tiff += struct.pack("<HHII", tag, 4 if tag < 258 else 3, 1, value)
    tiff += b"\0\0\0\0" + b"\0" * 256
    sof = struct.pack(">BHHB", 8, min(n, 65500), min(n, 65500), 3) + b"\x01\x11\x00" * 3
    jpeg = b"\xff\xd8\xff\xc0" + struct.pack(">H", len(sof) + 2) + sof + b"\xff\xd9"
    bmp = b"BM" + struct.pack("<IHHI", 54, 0, 0, 54) + struct.pack("<IiiHHIIiiII", 40, n, n,
                                                                    1, 24, 0, 0, 0, 0, 0, 0)  # fmt: skip
    return {
        ".png": bomb_png(n, n),
        ".tiff": tiff,
        ".jpg": jpeg,
        ".bmp": bmp + b"\0" * 64,
        ".ppm": f"P6\n{n} {n}\n255\n".encode() + b"\0" * 64,
        ".pfm": f"PF\n{n} {n}\n-1.0\n".encode() + b"\0" * 64,
        ".hdr": f"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {n} +X {n}\n".encode() + b"\0" * 64,
        ".gif": b"GIF89a" + struct.pack("<HH", min(n, 65535), min(n, 65535)) + b"\0" * 32,
    }


def ost_yaml(path: Path, width: int, height: int) -> Path:
    f = 0.9 * width
    path.write_text(
        f"image_width: {width}\nimage_height: {height}\ncamera_name: fuzz\n"
        "camera_matrix:\n  rows: 3\n  cols: 3\n"
        f"  data: [{f}, 0, {width / 2}, 0, {f}, {height / 2}, 0, 0, 1]\n"
        "distortion_model: plumb_bob\n"
        "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n"
    )
    return path


class Corpus:
    """The cases so far, and where their files go (``files``: inputs, ``outs``: outputs)."""

    def __init__(self, root: Path, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.files, self.outs = root / "in", root / "out"
        self.files.mkdir(parents=True, exist_ok=True)
        self.outs.mkdir(parents=True, exist_ok=True)
        self.cases: list[Case] = []

    def case(self, kind: str, argv: list[str], inputs: list[Path]) -> None:
        name = f"images/{kind}-{len(self.cases)}"
        self.cases.append(Case(name, tuple(argv), tuple(map(str, inputs))))

    def out(self, name: str) -> str:
        return str(self.outs / f"{len(self.cases)}-{name}")

    def kinds(self, *prefixes: str) -> list[Path]:
        """The first input of each case so far whose kind starts with one of ``prefixes``."""
        return [Path(c.inputs[0]) for c in self.cases
                if c.name.split("/")[1].startswith(prefixes)]  # fmt: skip


def valid(c: Corpus) -> list[Path]:
    """Every format x depth x channel count cv2.imwrite takes, at small sizes; odd shapes."""
    good: list[Path] = []
    for ext, (dtypes, channels) in FORMATS.items():
        for dtype in dtypes:
            for ch in channels:
                for _ in range(2):
                    size = (int(c.rng.integers(48, 200)), int(c.rng.integers(48, 200)))
                    img = convert(marker_image(c.rng, size), dtype, ch, c.rng)
                    p = c.files / f"v{len(good)}_{dtype}_{ch}{ext}"
                    try:
                        ok = cv2.imwrite(str(p), img)
                    except cv2.error:
                        ok = False
                    if ok and p.stat().st_size:
                        good.append(p)
    for p in good:
        c.case("valid", ["detect", str(p), "--json", c.out("d.jsonl")], [p])
    for w, h in ((1, 1), (1, 300), (300, 1), (2, 2), (7, 3), (4000, 8), (8, 2500)):
        p = c.files / f"shape_{w}x{h}.png"
        cv2.imwrite(str(p), c.rng.integers(0, 256, (h, w), dtype=np.uint8))
        c.case("shape", ["detect", str(p)], [p])
    return good


def damaged(c: Corpus, good: list[Path]) -> None:
    """Copies of valid files truncated, with bytes flipped, with a noise tail; garbage,
    empty and text files and folders under image names."""
    rng, files = c.rng, c.files
    pick = [good[int(i)] for i in rng.choice(len(good), size=min(len(good), 60), replace=False)]
    for p in pick:
        data = p.read_bytes()
        for k in range(2):
            q = files / f"trunc{k}_{len(c.cases)}_{p.name}"
            q.write_bytes(data[: int(rng.integers(0, len(data)))])
            c.case("truncated", ["detect", str(q)], [q])
        flipped = bytearray(data)
        for i in rng.integers(0, len(data), int(rng.integers(1, 40))):
            flipped[i] ^= int(rng.integers(1, 256))
        q = files / f"flip_{len(c.cases)}_{p.name}"
        q.write_bytes(bytes(flipped))
        c.case("flipped", ["detect", str(q), "--json", c.out("d.jsonl")], [q])
        q = files / f"tail_{len(c.cases)}_{p.name}"  # a header that is right, then noise
        q.write_bytes(data[:64] + rng.integers(0, 256, 2000, dtype=np.uint8).tobytes())
        c.case("noise-tail", ["detect", str(q)], [q])
    for ext in FORMATS:
        q = files / f"garbage_{len(c.cases)}{ext}"
        q.write_bytes(rng.integers(0, 256, int(rng.integers(1, 5000)), dtype=np.uint8).tobytes())
        c.case("garbage", ["detect", str(q)], [q])
        q = files / f"empty_{len(c.cases)}{ext}"
        q.write_bytes(b"")
        c.case("empty", ["detect", str(q)], [q])
        q = files / f"text_{len(c.cases)}{ext}"
        q.write_text("this is not an image\n" * 3)
        c.case("text", ["detect", str(q)], [q])
        d = files / f"folder_{len(c.cases)}{ext}"
        d.mkdir(exist_ok=True)
        c.case("dir-named-image", ["detect", str(d)], [d])


def bombs(c: Corpus, good: list[Path]) -> None:
    """Headers claiming far more pixels than memory allows, alone and in a batch."""
    for n in (60000, 6400, 20000):
        for ext, data in bomb_headers(n).items():
            q = c.files / f"bomb{n}{ext}"
            q.write_bytes(data)
            c.case("bomb", ["detect", str(q)], [q])
            batch = [good[0], q, good[1]]
            c.case("bomb-batch", ["detect", *map(str, batch)], batch)
    for w, h, colour in ((60000, 60000, 6), (1, 2**31 - 1, 0), (2**31 - 1, 1, 2), (6000, 6000, 0)):
        q = c.files / f"bomb_png_{w}x{h}.png"
        q.write_bytes(bomb_png(w, h, colour))
        c.case("bomb-png", ["detect", str(q)], [q])


def batches(c: Corpus, good: list[Path]) -> None:
    """Good and bad inputs together: every readable one must still be processed."""
    bad = c.kinds("garbage", "empty", "bomb-", "trunc")
    for _ in range(40):
        k = int(c.rng.integers(2, 6))
        batch = [good[int(i)] for i in c.rng.choice(len(good), k, replace=False)]
        batch.insert(int(c.rng.integers(0, k)), bad[int(c.rng.integers(0, len(bad)))])
        args = ["detect", *map(str, batch), "--json", c.out("d.jsonl")]
        if c.rng.random() < 0.5:
            args += ["--annotate", c.out("ann")]
        c.case("batch", args, batch)
    mixed = c.files / "mixed"
    mixed.mkdir(exist_ok=True)
    for p in good[:6] + bad[:4]:
        (mixed / p.name).write_bytes(p.read_bytes())
    args = ["detect", str(mixed), "--json", c.out("d.jsonl"), "--annotate", c.out("a")]
    c.case("folder", args, [mixed, *sorted(mixed.iterdir())])


def unwritable(c: Corpus, good: list[Path]) -> None:
    """--annotate and --json where nothing can be written (root ignores permissions, so:
    under a file, a file itself, /proc), and an annotated copy blocked by a folder."""
    a_file = c.files / "plain.txt"
    a_file.write_text("a file, not a folder\n")
    for _ in range(6):
        src = good[int(c.rng.integers(0, len(good)))]
        for kind, opt, target in (
            ("annotate-is-file", "--annotate", a_file),
            ("annotate-under-file", "--annotate", a_file / "ann"),
            ("annotate-proc", "--annotate", Path("/proc/markerservo-fuzz")),
            ("annotate-mp4-under-file", "--annotate", a_file / "a.mp4"),
            ("json-is-dir", "--json", c.files),
            ("json-under-file", "--json", a_file / "d.jsonl"),
            ("json-proc", "--json", Path("/proc/markerservo-fuzz.jsonl")),
        ):
            c.case(kind, ["detect", str(src), opt, str(target)], [src, a_file])
        blocked = Path(c.out("blocked"))
        blocked.mkdir(exist_ok=True)
        (blocked / (src.stem + ".png")).mkdir(exist_ok=True)  # where the copy would go
        (blocked / src.name).mkdir(exist_ok=True)
        c.case("annotate-blocked", ["detect", str(src), str(good[0]), "--annotate", str(blocked)],
               [src, good[0]])  # fmt: skip


def cameras(c: Corpus, good: list[Path]) -> None:
    """A calibration of another size, of twice the size, and of the right size."""
    for i, src in enumerate([p for p in good if p.suffix == ".png"][:8]):
        h, w = cv2.imread(str(src), cv2.IMREAD_UNCHANGED).shape[:2]
        wrong = ost_yaml(c.files / f"ost_wrong_{i}.yaml", w * 2 + 1, h + 3)
        scaled = ost_yaml(c.files / f"ost_scaled_{i}.yaml", w * 2, h * 2)
        right = ost_yaml(c.files / f"ost_right_{i}.yaml", w, h)
        for cam in (wrong, scaled, right):
            args = ["detect", str(src), "--camera", str(cam), "-s", "0.1"]
            c.case("camera", [*args, "--json", c.out("d.jsonl")], [src, cam])
        args = ["detect", str(src), str(good[-1]), "--camera", str(right), "-s", "0.1"]
        c.case("camera-batch", args, [src, good[-1], right])


def generate(root: Path, seed: int) -> list[Case]:
    c = Corpus(root, seed)
    good = valid(c)
    damaged(c, good)
    bombs(c, good)
    batches(c, good)
    unwritable(c, good)
    cameras(c, good)
    return c.cases
