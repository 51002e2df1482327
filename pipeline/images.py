"""PNG files of masks and difference images (8-bit RGB, top row first)."""
import struct
import zlib

import numpy as np

LIT = (255, 255, 255)
SHADOW = (0, 0, 0)
OUTSIDE = (128, 128, 128)
FALSE_SHADOW = (220, 40, 40)
FALSE_LIT = (40, 110, 230)
RIGHT_LIT = (235, 235, 235)
RIGHT_SHADOW = (60, 60, 60)


def write_png(path, rgb):
    """Write ``rgb`` ``(h, w, 3) uint8`` as a PNG file."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    h, w, _ = rgb.shape
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rgb.reshape(h, w * 3)], axis=1).tobytes()

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n")
        f.write(chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)))
        f.write(chunk(b"IDAT", zlib.compress(raw, 6)))
        f.write(chunk(b"IEND", b""))


def read_png_rgb(path):
    """Read a PNG written by :func:`write_png` back as ``(h, w, 3) uint8`` (for tests)."""
    with open(path, "rb") as f:
        data = f.read()
    pos, idat, size = 8, b"", None
    while pos < len(data):
        length, tag = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        if tag == b"IHDR":
            size = struct.unpack(">II", body[:8])
        elif tag == b"IDAT":
            idat += body
        pos += 12 + length
    w, h = size
    rows = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + w * 3)
    return rows[:, 1:].reshape(h, w, 3)


def _paint(shape, layers):
    img = np.zeros(shape + (3,), dtype=np.uint8)
    for mask, colour in layers:
        img[mask] = colour
    return img


def mask_image(shadow, domain):
    """White lit, black shadow, grey outside the domain; ``(h, w, 3) uint8``."""
    return _paint(shadow.shape, [(np.ones_like(domain), OUTSIDE), (domain & ~shadow, LIT), (domain & shadow, SHADOW)])


def diff_image(shadow, reference, domain):
    """Agreement in greys, false shadow in red, false lit in blue; ``(h, w, 3) uint8``."""
    return _paint(shadow.shape, [
        (np.ones_like(domain), OUTSIDE),
        (domain & ~shadow & ~reference, RIGHT_LIT), (domain & shadow & reference, RIGHT_SHADOW),
        (domain & shadow & ~reference, FALSE_SHADOW), (domain & ~shadow & reference, FALSE_LIT),
    ])
