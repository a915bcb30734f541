"""Application images: our 32-byte descriptor that *names* one of the
emulator's built-in kernels, and the build name a real SpiNNaker APLX carries
(docs/aplx.md). Shared by hosts (which write our images) and the emulator
(which only ever parses images: nothing received is executed).

    0   8  magic   b"SPNEMUAX"
    8   4  version 1 (LE)
    12  4  length  total image bytes (32, LE)
    16  16 kernel  ASCII name, NUL padded (e.g. b"idle")
"""
import re

from construct import Array, Bytes, Const, Int32ul, Struct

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


# --- real APLX files (spinnaker_tools) ------------------------------------------------
# An APLX starts with a table of 16-byte records {command, address, offset, size};
# commands 1..4 (fill/copy/zero/exec as in sark.h's aplx loader). The image's
# mkbuild-generated build info is `const char build_name[]` (the application name,
# cut to 15 characters, NUL padded to a word) followed by `const uint build_date`
# (Unix time).
AplxRecord = Struct("command" / Int32ul, "address" / Int32ul, "offset" / Int32ul,
                    "size" / Int32ul)
AplxTable = Array(4, AplxRecord)
APLX_COMMANDS = frozenset({1, 2, 3, 4})
BUILD_NAME_CHARS = 15
#: window searched for the build name (the largest sPyNNaker 7.4.1 image is 30 KiB)
APLX_SEARCH_BYTES = 64 * 1024
_BUILD_DATE_RANGE = (1262304000, 2208988800)         # 2010-01-01 .. 2040-01-01
_BUILD_NAME = re.compile(rb"(?<![A-Za-z0-9_])(?=([A-Za-z][A-Za-z0-9_]{0,14})\x00)")


APLX_COPY = 2          # {2, load address, offset in the file, size}: the image's data
APLX_MAX_RECORDS = 16


def aplx_extent(raw):
    """Bytes the APLX in ``raw`` occupies: the end of its last copied block (what lies
    beyond is stale memory, e.g. the tail of a larger image loaded before)."""
    end = AplxTable.sizeof()
    n = min(APLX_MAX_RECORDS, len(raw) // AplxRecord.sizeof())
    for i in range(n):
        rec = AplxRecord.parse(raw[16 * i:16 * i + 16])
        if rec.command not in APLX_COMMANDS:
            break
        if rec.command == APLX_COPY:
            end = max(end, rec.offset + rec.size)
    return min(end, len(raw))


def looks_like_aplx(raw):
    """True if ``raw`` starts with an APLX record table."""
    if len(raw) < AplxTable.sizeof():
        return False
    return AplxTable.parse(raw[:AplxTable.sizeof()])[0].command in APLX_COMMANDS


def build_name_field(name):
    """The bytes of ``build_name`` for an application called ``name``."""
    text = name.encode("ascii")[:BUILD_NAME_CHARS]
    return text.ljust((len(text) + 4) // 4 * 4, b"\0")


def find_build_name(raw, known=()):
    """The application name a real APLX carries, or None.

    ``known`` (full application names) are looked for first, as their exact
    16-byte ``build_name`` field followed by a plausible ``build_date``; any other
    NUL-padded identifier so placed is the fallback (for the log of an image that is
    not emulated).
    """
    raw = bytes(raw)
    raw = raw[:aplx_extent(raw)]

    def dated(end):
        if end + 4 > len(raw):
            return False
        date = int.from_bytes(raw[end:end + 4], "little")
        return _BUILD_DATE_RANGE[0] <= date < _BUILD_DATE_RANGE[1]

    for name in known:
        field = build_name_field(name)
        at = raw.find(field)
        while at >= 0:
            if at % 4 == 0 and dated(at + len(field)):
                return name
            at = raw.find(field, at + 1)
    found = None
    for m in _BUILD_NAME.finditer(raw):
        at = m.start()
        text = m.group(1).decode("ascii")
        field = build_name_field(text)
        if at % 4 or raw[at:at + len(field)] != field or not dated(at + len(field)):
            continue
        found = text
    return found
