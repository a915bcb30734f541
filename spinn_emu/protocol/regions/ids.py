"""Region ids of each kernel's SDRAM regions (sPyNNaker 7.4.1 ``PopulationMachineVertex.REGIONS``
= C ``regions.h``; ``SpikeSourcePoissonMachineVertex._PoissonSpikeSourceRegions``; ours for
the spike array)."""
from __future__ import annotations

from enum import IntEnum



# ---------------------------------------------------------------------------
# Region ids
# ---------------------------------------------------------------------------


class PopulationRegion(IntEnum):
    """Regions of a combined neuron+synapse core (sPyNNaker 7.4.1
    ``population_machine_vertex.py`` ``REGIONS``; C ``neuron/regions.h``)."""
    SYSTEM = 0
    CORE_PARAMS = 1
    NEURON_PARAMS = 2
    CURRENT_SOURCE_PARAMS = 3
    SYNAPSE_PARAMS = 4
    POPULATION_TABLE = 5
    SYNAPTIC_MATRIX = 6
    SYNAPSE_DYNAMICS = 7
    STRUCTURAL_DYNAMICS = 8
    NEURON_RECORDING = 9
    PROVENANCE_DATA = 10
    PROFILING = 11
    CONNECTOR_BUILDER = 12
    NEURON_BUILDER = 13
    BIT_FIELD_FILTER = 14
    RECORDING = 15
    INITIAL_VALUES = 16


class PoissonRegion(IntEnum):
    """Regions of a SpikeSourcePoisson core (sPyNNaker 7.4.1
    ``spike_source_poisson_machine_vertex.py`` ``_PoissonSpikeSourceRegions``)."""
    SYSTEM = 0
    POISSON_PARAMS = 1
    RATES = 2
    SPIKE_HISTORY = 3
    PROVENANCE = 4
    PROFILER = 5
    SDRAM_EDGE_PARAMS = 6
    EXPANDER = 7


class SpikeArrayRegion(IntEnum):
    """Regions of our SpikeSourceArray core ("array"; our own layout, docs/regions.md:
    sPyNNaker sends SpikeSourceArray spikes through its reverse IP tag source binary)."""
    SYSTEM = 0
    SPIKE_ARRAY_PARAMS = 1
    PROVENANCE = 2
