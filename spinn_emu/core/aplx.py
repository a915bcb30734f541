"""The board's side of application images: which built-in kernel an image selects.

Two kinds of image select a kernel (docs/aplx.md; formats in
:mod:`spinn_emu.protocol.aplx`): our 32-byte descriptor naming a kernel, and a
real SpiNNaker APLX whose build name is one of the sPyNNaker / FEC 7.4.1
binaries in :data:`EMULATED_BINARIES` (high-level emulation: our own
implementation of what that binary does, on the regions its host side writes).
Anything else leaves the core in RTE with the reason (and a real binary's name)
in its IOBUF; nothing received is ever executed.
"""
import importlib

from spinn_emu.protocol.aplx import (APLX_SEARCH_BYTES, IMAGE_MAGIC, IMAGE_SIZE,
                                     build_image as _build_image, find_build_name,
                                     looks_like_aplx, parse_image as _parse)
from spinn_emu.protocol.errors import ProtocolError

# kernel name -> "module:Class"
KERNELS = {
    "idle": "spinn_emu.core.kernels.idle:IdleKernel",
    "injector": "spinn_emu.core.kernels.injector:SpikeInjector",
    "gatherer": "spinn_emu.core.kernels.gatherer:LivePacketGatherer",
    "lif": "spinn_emu.core.kernels.neuron_core:LifNeuronCore",
    "izk": "spinn_emu.core.kernels.neuron_core:IzkNeuronCore",
    "lif_cond": "spinn_emu.core.kernels.neuron_core:LifCondNeuronCore",
    "poisson": "spinn_emu.core.kernels.poisson_core:PoissonSourceCore",
    "array": "spinn_emu.core.kernels.spike_array:SpikeSourceArrayCore",
    "neuron_expander": "spinn_emu.core.kernels.neuron_expander:NeuronExpander",
    "synapse_expander": "spinn_emu.core.kernels.synapse_expander_core:SynapseExpander",
    "delay_extension": "spinn_emu.core.kernels.delay_extension:DelayExtension",
    "extra_monitor": "spinn_emu.core.kernels.extra_monitor:ExtraMonitor",
    "data_speed_up_gatherer": "spinn_emu.core.kernels.extra_monitor:DataSpeedUpGatherer",
}

#: sPyNNaker / FEC 1!7.4.1 binaries (application name, as in the APLX's build name)
#: -> the kernel that emulates them on the regions the 7.4.1 host writes.
EMULATED_BINARIES = {
    "IF_curr_exp": "lif",
    "IZK_curr_exp": "izk",
    "IF_cond_exp": "lif_cond",
    "neuron_expander": "neuron_expander",
    "reverse_iptag_multicast_source": "injector",
    "data_speed_up_packet_gatherer": "data_speed_up_gatherer",
    "delay_extension": "delay_extension",
    "extra_monitor_support": "extra_monitor",
    "live_packet_gather": "gatherer",
    "spike_source_poisson": "poisson",
    "synapse_expander": "synapse_expander",
}

__all__ = ["APLX_SEARCH_BYTES", "EMULATED_BINARIES", "IMAGE_SIZE", "KERNELS", "Image",
           "ImageError", "build_image", "identify_image", "kernel_class", "parse_image"]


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


class Image:
    """What an image selects: ``kernel`` (a key of :data:`KERNELS`) and, for a real
    APLX, ``binary``, the application it is (None for our own descriptor)."""

    __slots__ = ("kernel", "binary")

    def __init__(self, kernel, binary=None):
        self.kernel = kernel
        self.binary = binary

    def __repr__(self):
        return f"Image({self.kernel!r}, binary={self.binary!r})"


def identify_image(raw):
    """-> :class:`Image` for the bytes at a load address (``raw``: at least
    IMAGE_SIZE bytes; up to APLX_SEARCH_BYTES for a real APLX), or raise
    ImageError naming the problem (and the binary, if it is a real one)."""
    raw = bytes(raw)
    if raw[:len(IMAGE_MAGIC)] == IMAGE_MAGIC:
        return Image(parse_image(raw))
    if looks_like_aplx(raw):
        name = find_build_name(raw, known=EMULATED_BINARIES)
        if name in EMULATED_BINARIES:
            return Image(EMULATED_BINARIES[name], name)
        what = f"binary {name!r}" if name else "an APLX without a build name"
        raise ImageError(f"{what} is not emulated (emulated: "
                         f"{', '.join(sorted(EMULATED_BINARIES))}); nothing is executed")
    return Image(parse_image(raw))          # raises with the magic in the message


def kernel_class(name):
    mod, cls = KERNELS[name].split(":")
    return getattr(importlib.import_module(mod), cls)
