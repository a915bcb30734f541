"""A neuron core's CORE_PARAMS, NEURON_PARAMS, CURRENT_SOURCE_PARAMS and SYNAPSE_PARAMS."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
from construct import Int32ul, Struct

from spinn_emu.protocol.errors import ProtocolError
from .common import _need, _pack, _words, encode_s1615, get_n_bits


# ---------------------------------------------------------------------------
# CORE_PARAMS (sPyNNaker population_machine_neurons._write_neuron_core_parameters,
# C neuron.c struct neuron_core_parameters)
# ---------------------------------------------------------------------------

MAX_NEURONS_PER_CORE = 256       #: sPyNNaker 7.x default / POP_TABLE_MAX_ROW_LENGTH
N_EXP_SYNAPSE_TYPES = 2
DEFAULT_N_COLOUR_BITS = 4

CoreParamsHeader = Struct(
    "has_key" / Int32ul,              # 0
    "n_neurons" / Int32ul,            # 4 n_neurons_to_simulate
    "n_neurons_peak" / Int32ul,       # 8 2**get_n_bits(max_atoms_per_core)
    "n_colour_bits" / Int32ul,        # 12
    "n_synapse_types" / Int32ul,      # 16
    # then ring_buffer_shifts[n_synapse_types], keys[n_neurons]
)


@dataclass(frozen=True)
class CoreParams:
    has_key: bool
    n_neurons: int
    n_neurons_peak: int
    n_colour_bits: int
    ring_buffer_shifts: tuple
    keys: np.ndarray

    @property
    def n_synapse_types(self) -> int:
        return len(self.ring_buffer_shifts)


def n_neurons_peak(max_atoms_per_core: int) -> int:
    return 1 << get_n_bits(max_atoms_per_core)


def build_core_params(n_neurons: int, ring_buffer_shifts: Sequence[int], keys=None,
                      n_colour_bits: int = DEFAULT_N_COLOUR_BITS,
                      max_atoms_per_core: int = MAX_NEURONS_PER_CORE) -> bytes:
    """CORE_PARAMS region. ``keys=None``: no key (the core sends nothing, has_key 0)."""
    if keys is not None and len(keys) != n_neurons:
        raise ProtocolError(f"core params: {len(keys)} keys for {n_neurons} neurons")
    hdr = CoreParamsHeader.build(dict(
        has_key=int(keys is not None), n_neurons=n_neurons,
        n_neurons_peak=n_neurons_peak(max_atoms_per_core), n_colour_bits=n_colour_bits,
        n_synapse_types=len(ring_buffer_shifts)))
    return hdr + _pack(ring_buffer_shifts) + _pack(keys if keys is not None else [0] * n_neurons)


def parse_core_params(raw, max_neurons: int = MAX_NEURONS_PER_CORE) -> CoreParams:
    w = _words(raw, "core params")
    _need(w, 5, "core params")
    has_key, n, peak, ncb, nst = (int(x) for x in w[:5])
    if has_key not in (0, 1):
        raise ProtocolError(f"core params: has_key {has_key} is neither 0 nor 1")
    if n == 0:
        raise ProtocolError("core params: 0 neurons")
    if n > max_neurons:
        raise ProtocolError(f"core params: {n} neurons, at most {max_neurons} per core")
    if peak & (peak - 1) or peak < n:
        raise ProtocolError(f"core params: n_neurons_peak {peak} is not a power of two >= {n}")
    if ncb > 16:
        raise ProtocolError(f"core params: {ncb} colour bits (at most 16)")
    if nst != N_EXP_SYNAPSE_TYPES:
        raise ProtocolError(f"core params: {nst} synapse types, exponential synapses have 2")
    _need(w, 5 + nst + n, f"core params for {n} neurons and {nst} synapse types")
    shifts = tuple(int(x) for x in w[5:5 + nst])
    for s in shifts:
        if s > 31:
            raise ProtocolError(f"core params: ring-buffer shift {s} > 31")
    keys = w[5 + nst:5 + nst + n].copy()
    if has_key and ncb and np.any(keys & np.uint32((1 << ncb) - 1)):
        i = int(np.nonzero(keys & np.uint32((1 << ncb) - 1))[0][0])
        raise ProtocolError(f"core params: key 0x{int(keys[i]):08x} of neuron {i} has its "
                            f"{ncb} colour bits set")
    return CoreParams(bool(has_key), n, peak, ncb, shifts, keys)


# ---------------------------------------------------------------------------
# NEURON_PARAMS: the host words of docs/kernels.md (lif.py / izk.py layouts)
# ---------------------------------------------------------------------------

#: IF_curr_exp defaults (sPyNNaker builds/if_curr_exp_base.py; chip-and-kernels §3.10)
LIF_DEFAULTS = dict(v=-65.0, v_rest=-65.0, cm=1.0, tau_m=20.0, i_offset=0.0, v_reset=-65.0,
                    tau_refrac=0.1, v_thresh=-50.0, tau_syn_E=5.0, isyn_exc=0.0,
                    tau_syn_I=5.0, isyn_inh=0.0)
#: IF_cond_exp defaults (builds/if_cond_exp_base.py)
LIF_COND_DEFAULTS = dict(v=-65.0, v_rest=-65.0, cm=1.0, tau_m=20.0, i_offset=0.0,
                         v_reset=-65.0, tau_refrac=0.1, v_thresh=-50.0, tau_syn_E=5.0,
                         tau_syn_I=5.0, e_rev_E=0.0, e_rev_I=-70.0, isyn_exc=0.0,
                         isyn_inh=0.0)
#: IZK_curr_exp defaults (builds/izk_curr_exp_base.py)
IZK_DEFAULTS = dict(a=0.02, b=0.2, c=-65.0, d=2.0, v=-70.0, u=-14.0, i_offset=0.0,
                    v_thresh=30.0, tau_syn_E=5.0, isyn_exc=0.0, tau_syn_I=5.0, isyn_inh=0.0)

LIF_NEURON_WORDS = 9
IZK_NEURON_WORDS = 9
#: input_type_params_t of the conductance input type: V_rev_E, V_rev_I
COND_INPUT_WORDS = 2
SYN_PARAM_WORDS = 5
#: NEURON_PARAMS words per neuron: LIF and IZK (neuron + threshold + synapses)
NEURON_WORDS_PER_NEURON = LIF_NEURON_WORDS + 1 + SYN_PARAM_WORDS
#: NEURON_PARAMS words per neuron: IF_cond_exp (neuron + input type + threshold + synapses)
LIF_COND_WORDS_PER_NEURON = LIF_NEURON_WORDS + COND_INPUT_WORDS + 1 + SYN_PARAM_WORDS


def neuron_params_n_words(n: int, per_neuron: int = NEURON_WORDS_PER_NEURON) -> int:
    """Words of the NEURON_PARAMS region for n neurons of ``per_neuron`` words each (LIF
    and IZK 9 + 1 + 5, the default; IF_cond_exp 9 + 2 + 1 + 5), plus n_steps."""
    return 1 + n * per_neuron


def _syn_words(p, dt_ms):
    s = encode_s1615
    return [s(p["tau_syn_E"]), s(p["isyn_exc"]), s(p["tau_syn_I"]), s(p["isyn_inh"]), s(dt_ms)]


def lif_param_words(neurons: Sequence[Mapping], n_steps: int = 1, dt_ms: float = 1.0) -> list:
    """What sPyNNaker 7.x writes for IF_curr_exp neurons (PyNN names; missing keys take
    :data:`LIF_DEFAULTS`)::

        [n_steps] + n * [V, V_rest, c_m, tau_m, I_offset, V_reset, tau_refrac, 0, dt]
                  + n * [v_thresh] + n * [tau_syn_E, isyn_exc, tau_syn_I, isyn_inh, dt]
    """
    s = encode_s1615
    ps = [{**LIF_DEFAULTS, **p} for p in neurons]
    out = [n_steps]
    for p in ps:
        out += [s(p["v"]), s(p["v_rest"]), s(p["cm"]), s(p["tau_m"]), s(p["i_offset"]),
                s(p["v_reset"]), s(p["tau_refrac"]), 0, s(dt_ms)]
    out += [s(p["v_thresh"]) for p in ps]
    for p in ps:
        out += _syn_words(p, dt_ms)
    return out


def lif_cond_param_words(neurons: Sequence[Mapping], n_steps: int = 1,
                         dt_ms: float = 1.0) -> list:
    """What sPyNNaker 7.x writes for IF_cond_exp neurons (PyNN names; missing keys take
    :data:`LIF_COND_DEFAULTS`): one block per component, as ``neuron_impl_standard``::

        [n_steps] + n * [V, V_rest, c_m, tau_m, I_offset, V_reset, tau_refrac, 0, dt]
                  + n * [e_rev_E, e_rev_I] + n * [v_thresh]
                  + n * [tau_syn_E, isyn_exc, tau_syn_I, isyn_inh, dt]
    """
    s = encode_s1615
    ps = [{**LIF_COND_DEFAULTS, **p} for p in neurons]
    out = [n_steps]
    for p in ps:
        out += [s(p["v"]), s(p["v_rest"]), s(p["cm"]), s(p["tau_m"]), s(p["i_offset"]),
                s(p["v_reset"]), s(p["tau_refrac"]), 0, s(dt_ms)]
    for p in ps:
        out += [s(p["e_rev_E"]), s(p["e_rev_I"])]
    out += [s(p["v_thresh"]) for p in ps]
    for p in ps:
        out += _syn_words(p, dt_ms)
    return out


def izk_param_words(neurons: Sequence[Mapping], n_steps: int = 1, dt_ms: float = 1.0) -> list:
    """IZK_curr_exp host words (missing keys take :data:`IZK_DEFAULTS`)::

        [n_steps] + n * [A, B, C, D, V, U, I_offset, dt, next_h = dt]
                  + n * [v_thresh] + n * [tau_syn_E, isyn_exc, tau_syn_I, isyn_inh, dt]
    """
    s = encode_s1615
    ps = [{**IZK_DEFAULTS, **p} for p in neurons]
    out = [n_steps]
    for p in ps:
        out += [s(p["a"]), s(p["b"]), s(p["c"]), s(p["d"]), s(p["v"]), s(p["u"]),
                s(p["i_offset"]), s(dt_ms), s(dt_ms)]
    out += [s(p["v_thresh"]) for p in ps]
    for p in ps:
        out += _syn_words(p, dt_ms)
    return out


def build_lif_params(neurons: Sequence[Mapping], n_steps: int = 1, dt_ms: float = 1.0) -> bytes:
    return _pack(lif_param_words(neurons, n_steps, dt_ms))


def build_lif_cond_params(neurons: Sequence[Mapping], n_steps: int = 1,
                          dt_ms: float = 1.0) -> bytes:
    return _pack(lif_cond_param_words(neurons, n_steps, dt_ms))


def build_izk_params(neurons: Sequence[Mapping], n_steps: int = 1, dt_ms: float = 1.0) -> bytes:
    return _pack(izk_param_words(neurons, n_steps, dt_ms))


def parse_neuron_params(raw, n_neurons: int,
                        per_neuron: int = NEURON_WORDS_PER_NEURON) -> np.ndarray:
    """-> the uint32 host words, checked for size (``per_neuron`` words a neuron: 15 for
    LIF/IZK, 17 for IF_cond_exp) and n_steps (the model maths is the kernel's)."""
    w = _words(raw, "neuron params")
    need = neuron_params_n_words(n_neurons, per_neuron)
    if w.size != need:
        raise ProtocolError(f"neuron params: {w.size} words, {need} expected for {n_neurons} "
                            f"neurons (1 + {per_neuron} per neuron)")
    if w[0] == 0:
        raise ProtocolError("neuron params: n_steps_per_timestep is 0")
    return w


def build_current_source_params() -> bytes:
    """CURRENT_SOURCE_PARAMS with no current sources (``[0]``); nothing else is supported."""
    return _pack([0])


def parse_current_source_params(raw) -> int:
    """-> the number of current sources (word 0); an empty region has none."""
    w = _words(raw, "current source parameters")
    return int(w[0]) if w.size else 0


# ---------------------------------------------------------------------------
# SYNAPSE_PARAMS (population_machine_synapses._write_synapse_parameters; synapses.c)
# ---------------------------------------------------------------------------

MAX_RING_BUFFER_BITS = 14       #: sPyNNaker population_vertex (32 KB of DTCM)
DEFAULT_INCOMING_SPIKE_BUFFER = 256

SynapseParamsHeader = Struct(
    "n_neurons" / Int32ul,                   # 0 max atoms per core
    "n_synapse_types" / Int32ul,             # 4
    "log_n_neurons" / Int32ul,               # 8 get_n_bits(n_neurons)
    "log_n_synapse_types" / Int32ul,         # 12 get_n_bits(n_synapse_types)
    "log_max_delay" / Int32ul,               # 16 get_n_bits(max delay slots)
    "drop_late_packets" / Int32ul,           # 20
    "incoming_spike_buffer_size" / Int32ul,  # 24
    # then ring_buffer_shifts[n_synapse_types]
)


@dataclass(frozen=True)
class SynapseParams:
    n_neurons: int
    n_synapse_types: int
    log_n_neurons: int
    log_n_synapse_types: int
    log_max_delay: int
    drop_late_packets: bool
    incoming_spike_buffer_size: int
    ring_buffer_shifts: tuple

    @property
    def ring_buffer_bits(self) -> int:
        return self.log_n_neurons + self.log_n_synapse_types + self.log_max_delay

    @property
    def n_delay_slots(self) -> int:
        return 1 << self.log_max_delay


def build_synapse_params(ring_buffer_shifts: Sequence[int], max_delay_slots: int = 16,
                         max_atoms_per_core: int = MAX_NEURONS_PER_CORE,
                         drop_late_packets: bool = False,
                         incoming_spike_buffer_size: int = DEFAULT_INCOMING_SPIKE_BUFFER) -> bytes:
    """SYNAPSE_PARAMS. ``max_delay_slots`` is the splitter's ``max_support_delay()``
    (ticks); the ring buffer gets ``2**get_n_bits(max_delay_slots)`` slots."""
    nst = len(ring_buffer_shifts)
    hdr = SynapseParamsHeader.build(dict(
        n_neurons=max_atoms_per_core, n_synapse_types=nst,
        log_n_neurons=get_n_bits(max_atoms_per_core), log_n_synapse_types=get_n_bits(nst),
        log_max_delay=get_n_bits(max_delay_slots), drop_late_packets=int(drop_late_packets),
        incoming_spike_buffer_size=incoming_spike_buffer_size))
    return hdr + _pack(ring_buffer_shifts)


def parse_synapse_params(raw) -> SynapseParams:
    w = _words(raw, "synapse params")
    _need(w, 7, "synapse params")
    n, nst, ln, lst, ld, drop, isb = (int(x) for x in w[:7])
    if nst != N_EXP_SYNAPSE_TYPES:
        raise ProtocolError(f"synapse params: {nst} synapse types, exponential synapses have 2")
    _need(w, 7 + nst, "synapse params with its ring-buffer shifts")
    if ln != get_n_bits(n):
        raise ProtocolError(f"synapse params: log_n_neurons {ln} != get_n_bits({n}) = "
                            f"{get_n_bits(n)}")
    if lst != get_n_bits(nst):
        raise ProtocolError(f"synapse params: log_n_synapse_types {lst} != get_n_bits({nst})")
    if ln + lst + ld > MAX_RING_BUFFER_BITS:
        raise ProtocolError(f"synapse params: ring buffer of {ln}+{lst}+{ld} = {ln + lst + ld} "
                            f"bits exceeds MAX_RING_BUFFER_BITS {MAX_RING_BUFFER_BITS}")
    if drop not in (0, 1):
        raise ProtocolError(f"synapse params: drop_late_packets {drop} is neither 0 nor 1")
    if isb == 0:
        raise ProtocolError("synapse params: incoming spike buffer size 0")
    shifts = tuple(int(x) for x in w[7:7 + nst])
    return SynapseParams(n, nst, ln, lst, ld, bool(drop), isb, shifts)
