"""The board's side of application images: which built-in kernel a name selects.

The image format itself (a 32-byte descriptor, docs/aplx.md) is in
:mod:`spinn_emu.protocol.aplx`. Any bytes that are not such an image, or
that name no kernel here, leave the core in RTE with the reason in its
IOBUF; nothing received is ever executed.
"""
import importlib

from spinn_emu.protocol.aplx import IMAGE_SIZE, build_image as _build_image, parse_image as _parse
from spinn_emu.protocol.errors import ProtocolError

# kernel name -> "module:Class"
KERNELS = {
    "idle": "spinn_emu.core.kernels.idle:IdleKernel",
    "injector": "spinn_emu.core.kernels.injector:SpikeInjector",
    "gatherer": "spinn_emu.core.kernels.gatherer:LivePacketGatherer",
    "lif": "spinn_emu.core.kernels.neuron_core:LifNeuronCore",
    "izk": "spinn_emu.core.kernels.neuron_core:IzkNeuronCore",
    "poisson": "spinn_emu.core.kernels.poisson_core:PoissonSourceCore",
    "array": "spinn_emu.core.kernels.spike_array:SpikeSourceArrayCore",
}

__all__ = ["IMAGE_SIZE", "KERNELS", "ImageError", "build_image", "kernel_class", "parse_image"]


class ImageError(Exception):
    """Why bytes at the load address are not a runnable image."""


def build_image(kernel):
    """An image for one of this board's kernels (``spinn_emu image``)."""
    if kernel not in KERNELS:
        raise ImageError(f"unknown kernel {kernel!r} (known: {', '.join(sorted(KERNELS))})")
    return _build_image(kernel)


def parse_image(raw):
    """-> kernel name, or raise ImageError naming the problem."""
    try:
        name = _parse(raw)
    except ProtocolError as e:
        raise ImageError(str(e)) from None
    if name not in KERNELS:
        raise ImageError(f"unknown kernel {name!r}")
    return name


def kernel_class(name):
    mod, cls = KERNELS[name].split(":")
    return getattr(importlib.import_module(mod), cls)
