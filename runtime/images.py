"""Frame codecs for recordings and pages: PNG with the standard library (lossless), JPEG through Pillow."""

from __future__ import annotations

import io
import struct
import zlib

import numpy as np


def _png_chunk(tag: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)


def encode_png(img: np.ndarray, level: int = 3) -> bytes:
    """uint8[H, W, 3] -> PNG bytes (8-bit RGB, 'Up' row filter), standard library only."""
    img = np.ascontiguousarray(img, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"expected an RGB image uint8[H, W, 3], got {img.shape}")
    h, w = img.shape[:2]
    rows = img.reshape(h, w * 3)
    up = rows.copy()
    up[1:] = rows[1:] - rows[:-1]  # uint8 arithmetic wraps mod 256, as PNG's filters do
    raw = np.concatenate([np.full((h, 1), 2, np.uint8), up], axis=1).tobytes()
    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", header) + _png_chunk(b"IDAT", zlib.compress(raw, level)) + (
        _png_chunk(b"IEND", b""))


def decode_png(data: bytes) -> np.ndarray:
    """PNG bytes -> uint8[H, W, 3]; 8-bit RGB with any row filter (other PNG kinds go through Pillow)."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG")
    pos, idat, header = 8, [], b""
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        tag, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + n]
        pos += 12 + n
        if tag == b"IHDR":
            header = body
        elif tag == b"IDAT":
            idat.append(body)
    w, h, depth, color, _, _, interlace = struct.unpack(">IIBBBBB", header)
    if (depth, color, interlace) != (8, 2, 0):
        return _decode_with_pillow(data)
    raw = np.frombuffer(zlib.decompress(b"".join(idat)), np.uint8).reshape(h, 1 + w * 3)
    out = np.zeros((h, w * 3), np.uint8)
    prev = np.zeros(w * 3, np.uint8)
    for y in range(h):
        f, line = raw[y, 0], raw[y, 1:]
        if f == 0:
            cur = line.copy()
        elif f == 2:
            cur = line + prev
        elif f == 1:
            cur = np.cumsum(line.reshape(w, 3), axis=0, dtype=np.uint8).reshape(-1)
        else:
            cur = np.zeros_like(line)
            for x in range(w * 3):
                a = int(cur[x - 3]) if x >= 3 else 0
                b = int(prev[x])
                if f == 3:
                    pred = (a + b) // 2
                else:  # Paeth
                    c = int(prev[x - 3]) if x >= 3 else 0
                    p = a + b - c
                    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                    pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                cur[x] = (int(line[x]) + pred) & 0xFF
        out[y] = cur
        prev = cur
    return out.reshape(h, w, 3)


def _decode_with_pillow(data: bytes) -> np.ndarray:
    try:
        from PIL import Image
    except ImportError as e:
        raise ImportError("decoding this image needs Pillow: pip install pillow") from e
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


def encode_image(img: np.ndarray, image_format: str = "png", quality: int = 90) -> bytes:
    """Compress one frame as ``png`` (standard library) or ``jpeg`` (needs Pillow)."""
    if image_format == "png":
        return encode_png(img)
    if image_format == "jpeg":
        try:
            from PIL import Image
        except ImportError as e:
            raise ImportError("JPEG recordings need Pillow: pip install pillow (or use image_format='png')") from e
        buf = io.BytesIO()
        Image.fromarray(np.ascontiguousarray(img, dtype=np.uint8)).save(buf, format="JPEG", quality=quality)
        return buf.getvalue()
    raise ValueError(f"image_format must be 'png' or 'jpeg', got {image_format!r}")


def decode_image(data: bytes, image_format: str) -> np.ndarray:
    return decode_png(data) if image_format == "png" else _decode_with_pillow(data)
