"""Images: PNG and JPEG read with Pillow (textures, golden images), PNG written with zlib and numpy
(screenshots and contact sheets out).
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from optimo_rt.errors import InputError
from optimo_rt.io.atomic import write_bytes_atomic

U8 = NDArray[np.uint8]
_SIGNATURE = b"\x89PNG\r\n\x1a\n"
IMAGE_FORMATS = ("PNG", "JPEG")


def encode_png(image: U8) -> bytes:
    """PNG bytes of an (H, W, 3|4) or (H, W) uint8 image, rows top to bottom."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim == 2:
        img = img[:, :, None]
    h, w, c = img.shape
    color = {1: 0, 3: 2, 4: 6}[c]
    packer = zlib.compressobj(6)
    parts = []
    rows = max(1, (1 << 22) // max(1, 1 + w * c))  # some 4 MB of rows at a time: no whole-image copies
    for top in range(0, h, rows):
        block = img[top : top + rows].reshape(-1, w * c)
        raw = np.zeros((len(block), 1 + w * c), dtype=np.uint8)  # filter byte 0 (none) on each row
        raw[:, 1:] = block
        parts.append(packer.compress(raw.tobytes()))
    parts.append(packer.flush())

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data))
            + kind
            + data
            + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
        )

    header = struct.pack(">IIBBBBB", w, h, 8, color, 0, 0, 0)
    return _SIGNATURE + chunk(b"IHDR", header) + chunk(b"IDAT", b"".join(parts)) + chunk(b"IEND", b"")


def write_png(path: str | Path, image: U8) -> None:
    write_bytes_atomic(path, encode_png(image))


def decode_image(data: bytes, source: str = "image") -> U8:
    """An (H, W, 4) RGBA uint8 image from PNG or JPEG bytes (read with Pillow); anything else, or a
    damaged file, raises InputError naming ``source``."""
    import io

    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(io.BytesIO(data)) as img:
            kind = img.format or "unknown"
            if kind not in IMAGE_FORMATS:
                raise InputError(source, "", f"a {kind} image: textures are read as PNG or JPEG")
            rgba = np.asarray(img.convert("RGBA"), dtype=np.uint8)
    except UnidentifiedImageError:
        raise InputError(source, "", "not a PNG or JPEG image") from None
    except (OSError, ValueError, SyntaxError) as e:
        raise InputError(source, "", f"damaged image data ({e})") from None
    return np.ascontiguousarray(rgba)


def decode_png(data: bytes, source: str = "PNG") -> U8:
    """An (H, W, 4) RGBA uint8 image from PNG bytes."""
    if not data.startswith(_SIGNATURE):
        raise InputError(source, "", "not a PNG image")
    return decode_image(data, source)


def read_png(path: str | Path) -> U8:
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as e:
        raise InputError(str(p), "", e.strerror or str(e)) from None
    return decode_png(data, str(p))
