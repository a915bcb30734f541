"""Partition: populations into core-sized slices.

``partition(network, max_atoms=None) -> [Slice]`` -- one slice per core, in
population order. A neuron slice is as large as the kernel allows
(:data:`MAX_ATOMS`), its DTCM estimate (:func:`dtcm_bytes`) fits the core's
64 KB (chip-and-kernels §7) and its expected synaptic matrix and recording fit a
core's share of a chip's SDRAM (:func:`sdram_atoms`); the real sizes are checked
again at placement, where the chip's free SDRAM is known. An injector is one slice whatever its size (it only turns
UDP events into packets).
"""
from dataclasses import dataclass

from host_tools.network import NEURON_MODELS, NetworkError, Population

DTCM = 64 * 1024                 # ARM968 data TCM per core
DTCM_RESERVED = 12 * 1024        # stack, SARK, the kernel's own statics (estimate)
MAX_ATOMS = {"lif": 256, "izk": 256, "lif_cond": 256, "poisson": 256, "array": 256}
MAX_INJECTOR_IDS = 1 << 12       # the key bits an injector slice owns (keys.py)
RING_SLOTS = 16                  # delay slots of the ring buffer (1..16 ticks)
# bytes per neuron in DTCM: state + params + synapse state, ring buffer (2 types x
# 16 slots x u16), recording indices and the spike bitfield (chip-and-kernels §7)
_PER_NEURON = {"lif": 32 + 12 + 4 + 2 * RING_SLOTS * 2 + 16,
               "izk": 36 + 12 + 4 + 2 * RING_SLOTS * 2 + 16,
               "lif_cond": 40 + 12 + 4 + 2 * RING_SLOTS * 2 + 16,
               "poisson": 48, "array": 16}


@dataclass(eq=False)
class Slice:
    """Neurons ``lo:hi`` of ``pop``; ``index`` is the slice's number in the mapping."""
    pop: Population
    lo: int
    hi: int
    index: int

    @property
    def n(self):
        return self.hi - self.lo

    @property
    def label(self):
        return f"{self.pop.label}[{self.lo}:{self.hi}]"


def dtcm_bytes(model, n):
    return DTCM_RESERVED + _PER_NEURON.get(model, 0) * n


def atoms_per_core(model, max_atoms=None):
    """The largest slice of ``model`` a core holds."""
    n = (max_atoms or {}).get(model, MAX_ATOMS.get(model, 1))
    while n > 1 and dtcm_bytes(model, n) > DTCM:
        n -= 1
    return n


RATES_SUFFIX = ":rates"          # the rate-control injector of a live_rates Poisson population


SDRAM_PER_CORE = 117 * 1024 * 1024 // 16     # a chip's free SDRAM shared by 16 app cores
RECORDING_BYTES = 1 << 20        # an allowance for the recording (sized to the run at load)


def incoming_bytes_per_neuron(network, pop):
    """Expected synaptic-matrix bytes per neuron of ``pop``: 4 bytes per synapse it
    receives, doubled for row padding (rows of a block are as long as its longest)."""
    n = 0.0
    for pr in network.projections:
        if pr.post != pop.label:
            continue
        n += pr.connector.per_post(network.population(pr.pre).size, pop.size)
    return 8.0 * n


def sdram_atoms(network, pop, budget=SDRAM_PER_CORE):
    """The most neurons of ``pop`` whose regions fit a core's share of SDRAM."""
    per = incoming_bytes_per_neuron(network, pop) + 64
    room = budget - RECORDING_BYTES
    return max(1, int(room // per)) if per > 0 else MAX_ATOMS.get(pop.model, 1)


def partition(network, max_atoms=None):
    """... and for each Poisson population with ``live_rates`` one more slice: the
    injector that carries rate changes to its cores (``label:rates``, ``controls`` =
    the population), as sPyNNaker's live Poisson control."""
    slices = []
    for p in network.populations:
        if p.model == "injector":
            if p.size > MAX_INJECTOR_IDS:
                raise NetworkError(f"population {p.label}: an injector takes at most "
                                   f"{MAX_INJECTOR_IDS} ids")
            step = p.size
        else:
            step = atoms_per_core(p.model, max_atoms)
            if p.model in NEURON_MODELS:
                step = min(step, sdram_atoms(network, p))
        for lo in range(0, p.size, step):
            slices.append(Slice(p, lo, min(p.size, lo + step), len(slices)))
        if p.model == "poisson" and p.live_rates:
            if p.size > MAX_INJECTOR_IDS:
                raise NetworkError(f"population {p.label}: live rates for at most "
                                   f"{MAX_INJECTOR_IDS} sources")
            ctl = Population(p.label + RATES_SUFFIX, "injector", p.size)
            ctl.controls = p.label
            slices.append(Slice(ctl, 0, p.size, len(slices)))
    return slices
