"""A minimal PNG writer (8-bit greyscale) for the demo's plots, so the project
needs no plotting library. PNG: signature, IHDR, one zlib IDAT, IEND."""
import struct
import zlib

import numpy as np


def _chunk(kind, data):
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def write_png(path, image):
    """``image``: 2-D uint8 array (rows top to bottom), 0 black .. 255 white."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    h, w = img.shape
    raw = b"".join(b"\0" + img[r].tobytes() for r in range(h))     # filter type 0 per row
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n")
        f.write(_chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)))
        f.write(_chunk(b"IDAT", zlib.compress(raw, 9)))
        f.write(_chunk(b"IEND", b""))


def raster(spikes, n_neurons, n_ticks, width=1000, height=500):
    """A spike raster (time across, neuron id down) as a greyscale image."""
    img = np.full((height, width), 255, np.uint8)
    if spikes:
        t = np.array([s[0] for s in spikes])
        i = np.array([s[1] for s in spikes])
        x = np.clip(t * width // max(n_ticks, 1), 0, width - 1)
        y = np.clip(i * height // max(n_neurons, 1), 0, height - 1)
        img[y, x] = 0
    return img
