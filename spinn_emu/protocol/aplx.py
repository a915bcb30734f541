"""The application-image format: a 32-byte descriptor that *names* one of the
emulator's built-in kernels (docs/aplx.md). Shared by hosts (which write it)
and the emulator (which only ever parses it: nothing received is executed).

    0   8  magic   b"SPNEMUAX"
    8   4  version 1 (LE)
    12  4  length  total image bytes (32, LE)
    16  16 kernel  ASCII name, NUL padded (e.g. b"idle")
"""
from construct import Bytes, Const, Int32ul, Struct

from spinn_emu.protocol.errors import ProtocolError

IMAGE_MAGIC = b"SPNEMUAX"
IMAGE_VERSION = 1
KERNEL_NAME_BYTES = 16

AplxImage = Struct(
    "magic" / Const(IMAGE_MAGIC),
    "version" / Int32ul,
    "length" / Int32ul,
    "kernel" / Bytes(KERNEL_NAME_BYTES),
)
IMAGE_SIZE = AplxImage.sizeof()


def build_image(kernel):
    """The image bytes that select ``kernel`` (validity of the name is the board's call)."""
    try:
        name = kernel.encode("ascii")
    except UnicodeEncodeError:
        raise ProtocolError(f"kernel name {kernel!r} is not ASCII") from None
    if not 0 < len(name) <= KERNEL_NAME_BYTES or b"\0" in name:
        raise ProtocolError(f"kernel name {kernel!r} must be 1-{KERNEL_NAME_BYTES} ASCII characters")
    return AplxImage.build(dict(version=IMAGE_VERSION, length=IMAGE_SIZE,
                                kernel=name.ljust(KERNEL_NAME_BYTES, b"\0")))


def parse_image(raw):
    """-> the kernel name in ``raw``, or ProtocolError naming the problem."""
    if len(raw) < IMAGE_SIZE or raw[:8] != IMAGE_MAGIC:
        raise ProtocolError("not a spinn_emu application image (magic "
                            f"{bytes(raw[:8]).hex()} != {IMAGE_MAGIC.hex()}); nothing is executed")
    img = AplxImage.parse(raw[:IMAGE_SIZE])
    if img.version != IMAGE_VERSION:
        raise ProtocolError(f"image version {img.version} is not {IMAGE_VERSION}")
    try:
        return img.kernel.rstrip(b"\0").decode("ascii")
    except UnicodeDecodeError:
        raise ProtocolError("kernel name is not ASCII") from None
