"""Application images: a descriptor that *names* one of our built-in kernels.

Nothing a host sends is ever executed: an "APLX" loaded by CMD_AR, CMD_AS,
CMD_APP_COPY_RUN or flood fill is only parsed as this descriptor. Any other
bytes (a real ARM APLX included) leave the core in RTE with the reason in its
IOBUF. Layout (little-endian, 32 bytes, documented in docs/aplx.md)::

    0   8  magic   b"SPNEMUAX"
    8   4  version 1
    12  4  length  total image bytes (32)
    16  16 kernel  ASCII name, NUL padded (e.g. b"idle")
"""
import importlib

from construct import Bytes, Const, Int32ul, Struct

IMAGE_MAGIC = b"SPNEMUAX"
IMAGE_VERSION = 1

AplxImage = Struct(
    "magic" / Const(IMAGE_MAGIC),
    "version" / Int32ul,
    "length" / Int32ul,
    "kernel" / Bytes(16),
)
IMAGE_SIZE = AplxImage.sizeof()

# kernel name -> "module:Class"
KERNELS = {
    "idle": "spinn_emu.core.kernels.idle:IdleKernel",
    "injector": "spinn_emu.core.kernels.injector:SpikeInjector",
    "gatherer": "spinn_emu.core.kernels.gatherer:LivePacketGatherer",
    "lif": "spinn_emu.core.kernels.neuron_core:LifNeuronCore",
    "izk": "spinn_emu.core.kernels.neuron_core:IzkNeuronCore",
    "poisson": "spinn_emu.core.kernels.poisson_core:PoissonSourceCore",
}


class ImageError(Exception):
    """Why bytes at the load address are not a runnable image."""


def build_image(kernel):
    if kernel not in KERNELS:
        raise ImageError(f"unknown kernel {kernel!r} (known: {', '.join(sorted(KERNELS))})")
    return AplxImage.build(dict(version=IMAGE_VERSION, length=IMAGE_SIZE,
                                kernel=kernel.encode().ljust(16, b"\0")))


def parse_image(raw):
    """-> kernel name, or raise ImageError naming the problem."""
    if len(raw) < IMAGE_SIZE or raw[:8] != IMAGE_MAGIC:
        raise ImageError("not a spinn_emu application image (magic "
                         f"{bytes(raw[:8]).hex()} != {IMAGE_MAGIC.hex()}); nothing is executed")
    img = AplxImage.parse(raw[:IMAGE_SIZE])
    if img.version != IMAGE_VERSION:
        raise ImageError(f"image version {img.version} is not {IMAGE_VERSION}")
    name = img.kernel.rstrip(b"\0")
    try:
        name = name.decode("ascii")
    except UnicodeDecodeError:
        raise ImageError("kernel name is not ASCII") from None
    if name not in KERNELS:
        raise ImageError(f"unknown kernel {name!r}")
    return name


def kernel_class(name):
    mod, cls = KERNELS[name].split(":")
    return getattr(importlib.import_module(mod), cls)
