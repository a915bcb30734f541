import struct
import zlib

import numpy as np

from spinn_emu.png import raster, write_png


def test_png_round_trip(tmp_path):
    img = (np.arange(12, dtype=np.uint8).reshape(3, 4) * 20)
    p = tmp_path / "x.png"
    write_png(p, img)
    raw = p.read_bytes()
    assert raw[:8] == b"\x89PNG\r\n\x1a\n"
    n, kind = struct.unpack(">I4s", raw[8:16])
    assert kind == b"IHDR" and struct.unpack(">II", raw[16:24]) == (4, 3)
    i = raw.index(b"IDAT")
    ln = struct.unpack(">I", raw[i - 4:i])[0]
    rows = zlib.decompress(raw[i + 4:i + 4 + ln])
    assert rows == b"".join(b"\0" + img[r].tobytes() for r in range(3))


def test_raster_marks_spikes():
    img = raster([(0, 0), (9, 9)], 10, 10, width=10, height=10)
    assert img[0, 0] == 0 and img[9, 9] == 0 and img[5, 5] == 255
