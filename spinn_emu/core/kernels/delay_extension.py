"""sPyNNaker 7.4.1's ``delay_extension.aplx``: delays a population's spikes by whole
stages for synapses whose delay exceeds the post core's ring buffer.

Regions (sPyNNaker ``DelayExtensionMachineVertex``): SYSTEM 0 (FEC's header),
DELAY_PARAMS 1, PROVENANCE 2 (TDMA 3 is not read). DELAY_PARAMS is C
``struct delay_parameters``::

    has_key, key, incoming_key, incoming_mask, n_atoms, n_delay_stages,
    n_delay_in_a_stage, clear_packets, n_colour_bits

Behaviour (sPyNNaker ``delay_extension.c``, the colour-bit version of 7.x):

* a received spike ``s`` with ``(s & incoming_mask) == incoming_key``: ``id = s &
  ~incoming_mask``, colour ``id & colour_mask``, neuron ``id >> n_colour_bits``; it is
  counted (saturating at 255) in time slot ``(T + ((T - colour) & colour_mask)) &
  slot_mask``; a packet with payload p counts p times;
* tick T: clear slot ``(T - 1 - n_delay_slots) & slot_mask`` once ``T > n_delay_slots``
  (``n_delay_slots = n_delay_stages * n_delay_in_a_stage``, the slots a power of two
  above it); then for each stage d = 0.. with ``T >= (d + 1) * n_delay_in_a_stage``,
  every neuron n counted in slot ``T - (d + 1) * n_delay_in_a_stage`` sends
  ``(key + ((d * n_atoms + n) << n_colour_bits)) | (T & colour_mask)``, with the count
  as payload if it is above 1.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from spinn_emu.core.tick_kernel import TickKernel

SYSTEM_REGION, DELAY_PARAMS_REGION, PROVENANCE_REGION = 0, 1, 2
DELAY_PARAMS_WORDS = 9
FEC_SIM_PROVENANCE_WORDS = 6
COUNTER_SATURATION = 255

# scalars ``sc`` (int64)
C_KEY, C_IN_KEY, C_IN_MASK, C_N, C_STAGES, C_PER_STAGE, C_NCB, C_SLOTS, C_SLOT_MASK = range(9)
C_HAS_KEY = 9
N_C = 10
# counters ``k`` (int64), in the C's provenance order
K_RECEIVED, K_PROCESSED, K_ADDED, K_SENT, K_OVERFLOW, K_DELAYS, K_SATURATED = range(7)
K_BAD_NEURON, K_BAD_KEY, K_LATE = 7, 8, 9
N_K = 12


@njit(cache=True)
def delay_receive(t, keys, payloads, has_payload, sc, counters, k):
    cm = (np.int64(1) << sc[C_NCB]) - 1
    colour = t & cm
    for i in range(keys.shape[0]):
        reps = np.int64(payloads[i]) if has_payload[i] else np.int64(1)
        if reps == 0:
            reps = 1
        s = np.int64(keys[i])
        for _ in range(reps):
            k[K_RECEIVED] += 1
            k[K_PROCESSED] += 1
            if (s & sc[C_IN_MASK]) != sc[C_IN_KEY]:
                k[K_BAD_KEY] += 1
                continue
            sid = s & (~sc[C_IN_MASK] & 0xFFFFFFFF)
            neuron = sid >> sc[C_NCB]
            if neuron >= sc[C_N]:
                k[K_BAD_NEURON] += 1
                continue
            late = (colour - (sid & cm)) & cm
            slot = (t + late) & sc[C_SLOT_MASK]
            if counters[slot, neuron] == COUNTER_SATURATION:
                k[K_SATURATED] += 1
            else:
                counters[slot, neuron] += 1
            k[K_ADDED] += 1


@njit(cache=True)
def delay_tick(t, sc, counters, k, out_keys, out_payloads, out_flags):
    """Tick ``t``: clear the expired slot, then the spikes of every stage due now.
    Returns the number of packets written to ``out_*``."""
    if t > sc[C_SLOTS]:
        counters[(t - 1 - sc[C_SLOTS]) & sc[C_SLOT_MASK], :] = 0
    cm = (np.int64(1) << sc[C_NCB]) - 1
    colour = t & cm
    n = sc[C_N]
    pos = 0
    for d in range(sc[C_STAGES]):
        delay = (d + 1) * sc[C_PER_STAGE]
        if t < delay:
            continue
        row = counters[(t - delay) & sc[C_SLOT_MASK]]
        for i in range(n):
            c = row[i]
            if c == 0 or not sc[C_HAS_KEY]:
                continue
            key = ((sc[C_KEY] + ((d * n + i) << sc[C_NCB])) | colour) & 0xFFFFFFFF
            out_keys[pos] = key
            out_payloads[pos] = c if c > 1 else 0
            out_flags[pos] = 1 if c > 1 else 0
            pos += 1
            k[K_SENT] += c
    return pos


def _next_pot(v: int) -> int:
    return 1 << max(0, int(v - 1).bit_length())


class DelayExtension(TickKernel):
    name = "delay_extension"

    def initialise(self):
        self.load_system_region(SYSTEM_REGION)
        raw = self.region_bytes(DELAY_PARAMS_REGION)
        if len(raw) < 4 * DELAY_PARAMS_WORDS:
            raise self._error(f"delay params: {len(raw)} bytes, {4 * DELAY_PARAMS_WORDS} "
                              "needed")
        (has_key, key, in_key, in_mask, n, stages, per_stage, _clear,
         ncb) = (int(w) for w in np.frombuffer(raw[:4 * DELAY_PARAMS_WORDS], "<u4"))
        if not 0 < n <= 1 << 16 or not 0 < stages <= 64 or not 0 < per_stage <= 1 << 12 \
                or ncb > 16:
            raise self._error(f"delay params: {n} atoms, {stages} stages of {per_stage}, "
                              f"{ncb} colour bits")
        self.check_output_region(PROVENANCE_REGION, "provenance region")
        slots = stages * per_stage
        pot = _next_pot(slots + 1)
        sc = np.zeros(N_C, np.int64)
        sc[[C_KEY, C_IN_KEY, C_IN_MASK, C_N, C_STAGES, C_PER_STAGE, C_NCB, C_SLOTS,
            C_SLOT_MASK, C_HAS_KEY]] = (key, in_key, in_mask, n, stages, per_stage, ncb,
                                         slots, pot - 1, has_key)
        self.sc = sc
        self.counters = np.zeros((pot, n), np.uint8)
        self.k = np.zeros(N_K, np.int64)
        self.out_keys = np.zeros(stages * n, np.uint32)
        self.out_payloads = np.zeros(stages * n, np.uint32)
        self.out_flags = np.zeros(stages * n, np.uint8)
        self.core.log(f"delay_extension: {n} atoms, {stages} stages of {per_stage} ticks, "
                      f"key 0x{key:08x}, incoming 0x{in_key:08x}/0x{in_mask:08x}\n")

    def tick(self, t, out):
        m = delay_tick(np.int64(t), self.sc, self.counters, self.k, self.out_keys,
                       self.out_payloads, self.out_flags)
        if not m:
            return
        flags = self.out_flags[:m]
        # in the C's order (stage, then neuron): runs of plain and payload packets
        cuts = np.flatnonzero(np.diff(flags)) + 1
        for a, b in zip(np.r_[0, cuts], np.r_[cuts, m]):
            keys = self.out_keys[a:b].copy()
            out.send(keys, self.out_payloads[a:b].copy() if flags[a] else None)

    def receive(self, t, keys, payloads, has_payload):
        keys = np.asarray(keys, dtype=np.uint32)
        if keys.size:
            delay_receive(np.int64(t), keys, np.asarray(payloads, dtype=np.uint32),
                          np.asarray(has_payload, dtype=np.uint8), self.sc, self.counters,
                          self.k)

    def pause(self, t):
        self.write_provenance(PROVENANCE_REGION,
                              [0] * FEC_SIM_PROVENANCE_WORDS + [int(x) for x in self.k])
