"""PNG reading and writing with zlib and numpy alone (textures in, screenshots and contact sheets out).

Reads 8-bit greyscale, grey+alpha, RGB, RGBA and palette images, non-interlaced. Rows filtered with
None, Sub and Up are reconstructed vectorized; Average and Paeth rows need a per-pixel recurrence.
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
_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}


def encode_png(image: U8) -> bytes:
    """PNG bytes of an (H, W, 3|4) or (H, W) uint8 image, rows top to bottom."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim == 2:
        img = img[:, :, None]
    h, w, c = img.shape
    color = {1: 0, 3: 2, 4: 6}[c]
    raw = np.zeros((h, 1 + w * c), dtype=np.uint8)
    raw[:, 1:] = img.reshape(h, w * c)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data))
            + kind
            + data
            + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
        )

    header = struct.pack(">IIBBBBB", w, h, 8, color, 0, 0, 0)
    return (
        _SIGNATURE
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(raw.tobytes(), 6))
        + chunk(b"IEND", b"")
    )


def write_png(path: str | Path, image: U8) -> None:
    write_bytes_atomic(path, encode_png(image))


def decode_png(data: bytes, source: str = "PNG") -> U8:
    """An (H, W, 4) RGBA uint8 image from PNG bytes; unsupported or damaged files raise InputError."""
    if not data.startswith(_SIGNATURE):
        raise InputError(source, "", "not a PNG image")
    pos = 8
    header = None
    palette = None
    alpha = None
    idat = []
    while pos + 8 <= len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        if len(body) < length:
            raise InputError(source, f"byte {pos}", "PNG image is truncated")
        pos += 12 + length
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"PLTE":
            palette = np.frombuffer(body, dtype=np.uint8).reshape(-1, 3)
        elif kind == b"tRNS":
            alpha = np.frombuffer(body, dtype=np.uint8)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
    if header is None:
        raise InputError(source, "", "PNG image has no header")
    w, h, depth, color, _, _, interlace = header
    if depth != 8 or color not in _CHANNELS or interlace:
        raise InputError(
            source, "IHDR", f"unsupported PNG (bit depth {depth}, colour type {color}, interlace {interlace})"
        )
    try:
        raw = zlib.decompress(b"".join(idat))
    except zlib.error as e:
        raise InputError(source, "IDAT", f"damaged PNG data: {e}") from None
    c = _CHANNELS[color]
    stride = w * c
    if len(raw) < h * (stride + 1):
        raise InputError(source, "IDAT", "PNG image data is truncated")
    rows = np.frombuffer(raw, dtype=np.uint8)[: h * (stride + 1)].reshape(h, stride + 1)
    out = np.zeros((h, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.uint8)
    for y in range(h):
        kind, line = rows[y, 0], rows[y, 1:]
        if kind == 0:
            cur = line.copy()
        elif kind == 1:
            cur = _unfilter_sub(line, c)
        elif kind == 2:
            cur = (line.astype(np.uint16) + prev).astype(np.uint8)
        elif kind in (3, 4):
            cur = _unfilter_sequential(line, prev, c, int(kind))
        else:
            raise InputError(source, f"row {y}", f"unknown PNG filter {kind}")
        out[y] = cur
        prev = cur
    img = out.reshape(h, w, c)
    if color == 3:
        if palette is None:
            raise InputError(source, "", "palette PNG without a palette")
        rgba = np.full((len(palette), 4), 255, dtype=np.uint8)
        rgba[:, :3] = palette
        if alpha is not None:
            rgba[: len(alpha), 3] = alpha
        return rgba[img[:, :, 0]]
    if c == 1:
        return np.concatenate([np.repeat(img, 3, axis=2), np.full((h, w, 1), 255, np.uint8)], axis=2)
    if c == 2:
        return np.concatenate([np.repeat(img[:, :, :1], 3, axis=2), img[:, :, 1:]], axis=2)
    if c == 3:
        return np.concatenate([img, np.full((h, w, 1), 255, np.uint8)], axis=2)
    return img


def _unfilter_sub(line: U8, bpp: int) -> U8:
    px = line.reshape(-1, bpp).astype(np.uint32)
    return (np.cumsum(px, axis=0) & 0xFF).astype(np.uint8).reshape(-1)


def _unfilter_sequential(line: U8, prev: U8, bpp: int, kind: int) -> U8:
    cur = bytearray(line.tobytes())
    up = prev.tobytes()
    n = len(cur)
    if kind == 3:
        for i in range(n):
            left = cur[i - bpp] if i >= bpp else 0
            cur[i] = (cur[i] + ((left + up[i]) >> 1)) & 0xFF
    else:
        for i in range(n):
            a = cur[i - bpp] if i >= bpp else 0
            b = up[i]
            c = up[i - bpp] if i >= bpp else 0
            p = a + b - c
            pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
            pred = a if (pa <= pb and pa <= pc) else (b if pb <= pc else c)
            cur[i] = (cur[i] + pred) & 0xFF
    return np.frombuffer(bytes(cur), dtype=np.uint8)


def read_png(path: str | Path) -> U8:
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as e:
        raise InputError(str(p), "", e.strerror or str(e)) from None
    return decode_png(data, str(p))
