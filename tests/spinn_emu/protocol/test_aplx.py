import pytest

from spinn_emu.protocol.aplx import IMAGE_SIZE, build_image, parse_image
from spinn_emu.protocol.errors import ProtocolError


def test_image_bytes_field_by_field():
    img = build_image("lif")
    assert IMAGE_SIZE == 32 and len(img) == 32
    assert img[0:8] == b"SPNEMUAX"                       # magic
    assert img[8:12] == b"\x01\x00\x00\x00"              # version 1
    assert img[12:16] == b"\x20\x00\x00\x00"             # length 32
    assert img[16:32] == b"lif" + b"\0" * 13             # kernel name
    assert parse_image(img) == "lif"


@pytest.mark.parametrize("raw", [b"", b"\x7fELF" + bytes(60), b"SPNEMUAX" + bytes(8),
                                 b"SPNEMUAX\x02\x00\x00\x00" + bytes(20)])
def test_refused(raw):
    with pytest.raises(ProtocolError):
        parse_image(raw)


@pytest.mark.parametrize("name", ["", "x" * 17, "n\u00e9"])
def test_bad_names(name):
    with pytest.raises(ProtocolError):
        build_image(name)
