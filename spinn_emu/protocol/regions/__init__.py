"""SDRAM regions of the computing kernels: the data-spec pointer table and every region layout.

Shared by the emulator (chip side: ``parse_*``) and the host tools (``build_*``), one
module per region family; host-side mapping rules are in host_tools.mapping.rules. Pure
codecs: bytes in, numbers out and back; no memory access, no numba. Every parser raises
:class:`~spinn_emu.protocol.errors.ProtocolError` naming the problem. The byte-offset
tables of every region are in ``docs/regions.md``.

Where sPyNNaker 1!7.4.1 / SpiNNFrontEndCommon 1!7.4.1 have a layout for the same data we
use theirs (cited per section); where we differ it is said so.

* **Pointer table** (FEC ``data_specification.h``, ``data_specification.c``): vcpu
  ``user0`` points at ``{magic 0xAD130AD6, version 0x00010000, 32 x {pointer, checksum,
  n_words}}``; checksum = 32-bit wrapping sum of the region's ``n_words`` words; a region
  with pointer 0 or n_words 0 is not checked. Deviation: FEC zeroes checksum and n_words
  after checking; we leave the table as the host wrote it (the parsers use n_words as the
  region size) and check again at every initialisation.
* **Region ids**: :class:`PopulationRegion` (sPyNNaker 7.4.1
  ``PopulationMachineVertex.REGIONS`` = C ``regions.h``) and :class:`PoissonRegion`
  (``SpikeSourcePoissonMachineVertex._PoissonSpikeSourceRegions``).
"""
from .ids import *  # noqa: F401,F403
from .common import *  # noqa: F401,F403
from .table import *  # noqa: F401,F403
from .system import *  # noqa: F401,F403
from .neuron import *  # noqa: F401,F403
from .synapses import *  # noqa: F401,F403
from .recording import *  # noqa: F401,F403
from .provenance import *  # noqa: F401,F403
from .poisson import *  # noqa: F401,F403
from .spike_array import *  # noqa: F401,F403
from .common import _need, _pack, _words  # noqa: F401
