"""IF_curr_exp ("lif"), IF_cond_exp ("lif_cond") and IZK_curr_exp ("izk") cores:
sPyNNaker 7.4.1's combined neuron+synapse application (``c_main.c``, ``neuron.c``,
``synapses.c``, ``spike_processing.c``, ``population_table_binary_search_impl.c``,
``neuron_recording.h``).

Configuration comes from the core's SDRAM regions (vcpu user0 -> data-spec pointer table,
region ids :class:`~spinn_emu.protocol.regions.PopulationRegion`, layouts in
``docs/regions.md``). Everything is read once in :meth:`NeuronCore.initialise`; the
synaptic rows become numpy arrays, so spike processing never reads SDRAM.

Per tick T (chip-and-kernels §3.4):

* :meth:`tick` -- record the packets of the last tick (sPyNNaker's per-timestep channel),
  transfer ring-buffer slot ``T mod D`` into the synapses and run ``lif_tick``/
  ``lif_cond_tick``/``izk_tick`` (the bit-exact kernels of :mod:`.lif` /
  :mod:`.lif_cond` / :mod:`.izk`), send one MC packet per spike with
  key ``neuron_key | (T & colour_mask)`` (§3.8) and stage the recordings;
* :meth:`receive` -- every packet goes into the input spike buffer (a payload packet adds
  its key ``payload`` times); each spike is looked up in the master population table
  (binary search), its rows are walked and the weights added to slot
  ``(T - lateness + delay) mod D`` with uint16 saturation (§3.5-§3.9);
* :meth:`end_tick` -- append the staged records to the SDRAM recording channels.

Modelling choices (see also docs/regions.md):

* The packets of one :meth:`receive` call arrive as one burst: the input buffer
  (``incoming_spike_buffer_size`` rounded to a power of two, minus one, as spinn_common's
  ``circular_buffer``: 255 usable entries for 256) takes spikes until full, the rest are
  counted as ``n_buffer_overflows``. The buffer is empty again by the next tick, so
  ``drop_late_packets`` never drops anything (``n_late_packets`` stays 0).
* ``n_late_spikes`` keeps the C's ``late_spikes += colour_delay & 1``; our own
  ``spikes_late`` counts every spike with a non-zero lateness.
* No plastic rows, current sources, on-chip expanders or bitfield filters; state is not
  written back to SDRAM at pause (no resume).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from spinn_emu.core.app_core import KernelError
from spinn_emu.memory import MemoryFault
from spinn_emu.protocol import regions as L
from spinn_emu.protocol.errors import ProtocolError
from spinn_emu.router.mc import FLAG_SHIFT

from . import izk as _izk
from . import lif as _lif
from . import lif_cond as _lif_cond
from .deliveries import as_rows
from .prefetch import prefetch
from .recording import (RecordingChannels, RecordingKernel, channel_append,  # noqa: F401
                        channel_append_pair)

R = L.PopulationRegion

# --- counters (int64 array), names as in sPyNNaker's provenance ----------------------
K_PRE_SYN = 0           # n_pre_synaptic_events
K_SAT = 1               # n_saturations
K_GHOST = 2             # n_ghost_searches (entry found, no valid row)
K_INVALID = 3           # n_invalid_pop_table_hits (no entry matched)
K_SKIPPED = 4           # n_skipped_synapses
K_LATE = 5              # n_late_spikes (the C's colour_delay & 1)
K_MAX_LATE = 6          # max_late_spike
K_OVERFLOW = 7          # n_buffer_overflows
K_DMAS = 8              # n_dmas_complete
K_PROCESSED = 9         # n_spikes_processed
K_MAX_FILL = 10         # max_size_input_buffer
K_PACKETS = 11          # ours: packets received
K_SPIKES_RX = 12        # ours: spikes taken into the input buffer
K_LATE_TOTAL = 13       # ours: spikes with lateness > 0
K_OOR = 14              # ours: spikes whose neuron id is beyond its block's rows
K_PKT_TICK = 15         # packets since the start of the current tick
K_LAST_ROW = 16         # row in the DMA buffer (the same row again in a burst: no DMA)
K_SENT = 17             # ours: spikes sent
N_K = 18

# --- synapse configuration (int64 array) ---------------------------------------------
CF_TIB = 0              # synapse_type_index_bits
CF_DELAY_MASK = 1       # synapse_delay_mask
CF_DMS = 2              # synapse_delay_mask_shifted
CF_RB_MASK = 3          # ring_buffer_mask
CF_CAPACITY = 4         # input spike buffer capacity
CF_PT_ORDERED = 5       # ours: the master population table is ordered (pop_table_ordered)
N_CF = 6


# ---------------------------------------------------------------------------
# numba: spike processing
# ---------------------------------------------------------------------------

#: spikes between a row's prefetch and its processing in pass 2 (the Sharp 2012 batch's
#: receive: 8 -> 505-728 us a tick, 24-48 -> 502-513, 96 -> 603-643; docs/performance.md §11)
AHEAD = 32


@njit(cache=True)
def _receive(t, rows, order, core, pt, al, row_off, row_words, ring, cf, k, in_buf):
    """One burst of packets: input buffer (with overflow counting), then every spike.
    The packets are the delivery rows ``rows[order[i]]`` with core bit ``core`` set
    (:mod:`.deliveries`).
    ``pt`` rows: the master population table's key, mask, start, count, n_colour_bits,
    core_mask, mask_shift, n_neurons; ``al`` rows: the address list's valid, base row,
    n_rows; ``in_buf`` (4 x capacity): the input spike buffer as pass 1 leaves it
    (each accepted packet's table entry, neuron id, colour and count).

    Per spike (``population_table_get_first_address`` / ``_get_next_address``): the
    binary search ``population_table_position_in_the_master_pop_array`` (no entry: an
    invalid hit), then each valid address-list item's row
    (``synapses_process_synaptic_row`` + ``process_fixed_synapses``): each weight goes
    into slot ``(t - lateness + delay) mod D`` with uint16 saturation.

    Two passes, the same result as the C's one spike at a time: pass 1 fills the input
    buffer (``in_buf``) and prefetches each spike's row offsets; pass 2 processes the
    rows, prefetching those of the spike ``AHEAD`` on (the first ``AHEAD`` at the end of
    pass 1), so that the rows' cache misses overlap each other and the work, and no
    prefetch waits for an offset still in memory.
    When the table is ordered (``CF_PT_ORDERED``: see :func:`pop_table_ordered`) the
    binary search can only find the entry the last spike matched if the spike matches
    it, so that entry is tried first (spikes of one source come together).

    Written as loop nests over 2-d indexing, with no helper taking arrays: numba
    increments and decrements reference counts for every array a loop body binds or
    passes, which per spike cost more than the spike itself. Allocation-free."""
    n_pt = pt.shape[1]
    tib = cf[CF_TIB]
    dms = cf[CF_DMS]
    rb_mask = cf[CF_RB_MASK]
    delay_mask = cf[CF_DELAY_MASK]
    cap = cf[CF_CAPACITY]
    ordered = cf[CF_PT_ORDERED] != 0
    # the counters are kept in locals and written back once: a store into ``k`` in
    # the loops would make the compiler reload every table after it (may alias)
    accepted = np.int64(0)
    n_packets = np.int64(0)
    n_overflow = np.int64(0)
    n_invalid = np.int64(0)
    n_late_total = np.int64(0)
    n_oor = np.int64(0)
    n_processed = np.int64(0)
    n_dmas = np.int64(0)
    n_late = np.int64(0)
    max_late = k[K_MAX_LATE]
    n_ghost = np.int64(0)
    n_pre = np.int64(0)
    n_skipped = np.int64(0)
    n_sat = np.int64(0)
    # pass 1: the input buffer
    n_buf = np.int64(0)
    last_pos = np.int64(-1)
    for i in range(order.shape[0]):
        d = order[i]
        word = rows[d, 3]
        if not (word >> core) & 1:
            continue
        n_packets += 1
        reps = np.int64(1)
        if (word >> FLAG_SHIFT) & 1:
            reps = rows[d, 2]
        room = cap - accepted
        take = reps if reps <= room else room
        n_overflow += reps - take
        if take <= 0:
            continue
        accepted += take
        spike = rows[d, 1]
        # the master population table entry (binary search)
        if ordered and last_pos >= 0 and (spike & pt[1, last_pos]) == pt[0, last_pos]:
            pos = last_pos
        else:
            pos = np.int64(-1)
            imin = np.int64(0)
            imax = np.int64(n_pt)
            while imin < imax:
                imid = (imax + imin) >> 1
                if (spike & pt[1, imid]) == pt[0, imid]:
                    pos = imid
                    break
                elif pt[0, imid] < spike:
                    imin = imid + 1
                else:
                    imax = imid
            last_pos = pos
        if pos < 0:
            n_invalid += take
            continue
        cm = pt[5, pos]
        sh = pt[6, pos]
        core_index = (spike >> sh) & cm
        local = spike & (~(pt[1, pos] | (cm << sh)) & 0xFFFFFFFF)
        nid = (local >> pt[4, pos]) + core_index * pt[7, pos]
        in_buf[0, n_buf] = pos
        in_buf[1, n_buf] = nid
        in_buf[2, n_buf] = local & ((np.int64(1) << pt[4, pos]) - 1)     # the colour
        in_buf[3, n_buf] = take
        n_buf += 1
        for j in range(pt[2, pos], pt[2, pos] + pt[3, pos]):
            if al[0, j] and nid < al[2, j]:
                prefetch(row_off, al[1, j] + nid)
    if n_packets == 0:
        return                   # none of the chip's rows is this core's: no callback
    # the first AHEAD spikes' rows
    for m in range(min(n_buf, AHEAD)):
        pos = in_buf[0, m]
        nid = in_buf[1, m]
        for j in range(pt[2, pos], pt[2, pos] + pt[3, pos]):
            if al[0, j] and nid < al[2, j]:
                r = al[1, j] + nid
                prefetch(row_words, row_off[r])
                prefetch(row_words, row_off[r + 1] - 1)
    # pass 2: each buffered spike's rows
    last_row = np.int64(-1)      # a new DMA chain: nothing in the row buffer yet
    for m in range(n_buf):
        if m + AHEAD < n_buf:    # the rows of the spike AHEAD on
            pos = in_buf[0, m + AHEAD]
            nid = in_buf[1, m + AHEAD]
            for j in range(pt[2, pos], pt[2, pos] + pt[3, pos]):
                if al[0, j] and nid < al[2, j]:
                    r = al[1, j] + nid
                    prefetch(row_words, row_off[r])
                    prefetch(row_words, row_off[r + 1] - 1)
        pos = in_buf[0, m]
        nid = in_buf[1, m]
        colour_mask = (np.int64(1) << pt[4, pos]) - 1
        colour_delay = ((t & colour_mask) - in_buf[2, m]) & colour_mask
        colour_delay_shifted = colour_delay << tib
        masked_time = ((t - colour_delay) & delay_mask) << tib
        first = pt[2, pos]
        last = first + pt[3, pos]
        for _ in range(in_buf[3, m]):
            if colour_delay:
                n_late_total += 1
            found = False
            for j in range(first, last):
                if not al[0, j]:
                    continue
                found = True
                if nid >= al[2, j]:
                    n_oor += 1
                    continue
                r = al[1, j] + nid
                n_processed += 1
                if r != last_row:
                    n_dmas += 1
                    last_row = r
                # the row
                n_late += colour_delay & 1
                if colour_delay > max_late:
                    max_late = colour_delay
                a = row_off[r]
                b = row_off[r + 1]
                n_pre += b - a
                # (indices unsigned: no negative-index wraparound in the hottest lines)
                if colour_delay == 0:
                    # on time: no synapse's delay can have passed (d <= 0 never holds)
                    for q in range(np.uint64(a), np.uint64(b)):
                        w = np.int64(row_words[q])
                        idx = np.uint64((w + masked_time) & rb_mask)
                        acc = np.int64(ring[idx]) + (w >> 16)
                        if acc & 0x10000:
                            acc = 0xFFFF
                            n_sat += 1
                        ring[idx] = acc
                    continue
                for q in range(np.uint64(a), np.uint64(b)):
                    w = np.int64(row_words[q])
                    d = w & dms
                    if d != 0 and d <= colour_delay_shifted:
                        n_skipped += 1
                        continue
                    idx = np.uint64((w + masked_time) & rb_mask)
                    acc = np.int64(ring[idx]) + (w >> 16)
                    if acc & 0x10000:
                        acc = 0xFFFF
                        n_sat += 1
                    ring[idx] = acc
            if not found:
                n_ghost += 1
    k[K_PACKETS] += n_packets
    k[K_PKT_TICK] += n_packets
    k[K_OVERFLOW] += n_overflow
    k[K_INVALID] += n_invalid
    k[K_LATE_TOTAL] += n_late_total
    k[K_OOR] += n_oor
    k[K_PROCESSED] += n_processed
    k[K_DMAS] += n_dmas
    k[K_LATE] += n_late
    k[K_MAX_LATE] = max_late
    k[K_GHOST] += n_ghost
    k[K_PRE_SYN] += n_pre
    k[K_SKIPPED] += n_skipped
    k[K_SAT] += n_sat
    k[K_LAST_ROW] = last_row
    if accepted > k[K_MAX_FILL]:
        k[K_MAX_FILL] = accepted
    k[K_SPIKES_RX] += accepted


def pop_table_ordered(keys, masks) -> bool:
    """True if every entry's keys form one range (the mask's ones above its zeros, no
    key bit outside the mask) and the ranges ascend without overlapping. Then a
    spike matches one entry at most, and the binary search finds it."""
    end = -1
    for key, mask in zip(keys.tolist(), masks.tolist()):
        free = ~mask & 0xFFFFFFFF
        if free & (free + 1) or key & free or key <= end:
            return False
        end = key | free
    return True


@njit(cache=True)
def _spike_keys(spiked, keys, colour, out):
    """One key per spike (``send_spike``): ``keys[i] | colour``. Returns the count."""
    m = 0
    c = np.uint32(colour)
    for i in range(spiked.shape[0]):
        for _ in range(spiked[i]):
            out[m] = keys[i] | c
            m += 1
    return m


# ---------------------------------------------------------------------------
# numba: recording (neuron_recording.h)
# ---------------------------------------------------------------------------

@njit(cache=True)
def _neuron_record(t, rec, spiked, var_meta, var_idx, var_buf, bf_meta, bf_idx, bf_buf):
    """``neuron_recording_setup_for_next_recording`` + ``neuron_recording_record(t)``.

    ``var_meta`` rows: source row, rate, count, increment, n_recording of each matrix
    variable; ``bf_meta``: rate, count, increment, n_recording, n_words of the spikes.
    Returns a bitmask: bit j = matrix variable j committed, bit n_vars = spikes committed.
    """
    var_src = var_meta[0]
    var_rate = var_meta[1]
    var_count = var_meta[2]
    var_inc = var_meta[3]
    var_nrec = var_meta[4]
    bf_rate = bf_meta[0:1]
    bf_count = bf_meta[1:2]
    bf_inc = bf_meta[2:3]
    bf_nwords = bf_meta[4:5]
    mask = 0
    n = spiked.shape[0]
    for j in range(var_src.shape[0]):
        if var_count[j] == var_rate[j]:
            var_count[j] = 1
            var_buf[j, 0] = np.int32(np.int64(t) & 0xFFFFFFFF)
            nrec = var_nrec[j]
            row = var_src[j]
            for i in range(n):
                slot = var_idx[j, i]
                if slot < nrec:
                    var_buf[j, 1 + slot] = rec[row, i]
            mask |= 1 << j
        else:
            var_count[j] += var_inc[j]
    if bf_rate[0] != 0:
        if bf_count[0] == 1:
            for w in range(bf_nwords[0]):
                bf_buf[1 + w] = 0
        for i in range(n):
            if spiked[i] != 0:
                slot = bf_idx[i]
                bf_buf[1 + (slot >> 5)] |= np.uint32(1) << np.uint32(slot & 31)
    if bf_count[0] == bf_rate[0]:
        bf_count[0] = 1
        empty = True
        for w in range(bf_nwords[0]):
            if bf_buf[1 + w] != 0:
                empty = False
        if not empty:
            bf_buf[0] = np.uint32(np.int64(t) & 0xFFFFFFFF)
            mask |= 1 << var_src.shape[0]
    else:
        bf_count[0] += bf_inc[0]
    return mask


# ---------------------------------------------------------------------------
# numba: one core's timer callback (the same call for one core and for a batch)
# ---------------------------------------------------------------------------

MODEL_LIF = 0
MODEL_IZK = 1
MODEL_LIF_COND = 2
# per-core scalars (int64 array ``sc``)
SC_MODEL = 0            # MODEL_LIF / MODEL_IZK / MODEL_LIF_COND
SC_N_STEPS = 1          # n_steps_per_timestep
SC_DELAY_MASK = 2       # ring-buffer slots - 1
SC_TIB = 3              # synapse_type_index_bits
SC_SLOT_LEN = 4         # n_synapse_types << log_n_neurons
SC_HAS_KEY = 5
SC_COLOUR_MASK = 6
SC_PPT_CHANNEL = 7      # packets-per-timestep channel, -1 if not recorded
SC_BF_REC_WORDS = 8     # words of one spike record
N_SC = 9
# tick counters (int64 array ``tk``)
TK_TICKS = 0            # ticks run
TK_LAST = 1             # the last tick run


@njit(cache=True)
def neuron_core_tick(t, sc, params, syn, state, ring, rb_shifts, keys, rec, spiked,
                     var_meta, var_idx, var_buf, bf_meta, bf_idx, bf_buf, k, tk,
                     buf, cb, meta, out_keys, pos):
    """Timer callback of one neuron core at its tick ``t``: record last tick's packet
    count, transfer ring-buffer slot ``t mod D``, run the model, write one key per
    spike from ``out_keys[pos]`` on, record into the pinned channels (``buf``, ``cb``,
    ``meta``: :class:`.recording.RecordingChannels`). Returns the new ``pos``.
    Allocation-free."""
    if sc[SC_PPT_CHANNEL] >= 0:
        channel_append_pair(buf, cb, meta, sc[SC_PPT_CHANNEL], t & 0xFFFFFFFF,
                            k[K_PKT_TICK])
    k[K_PKT_TICK] = 0
    base = (t & sc[SC_DELAY_MASK]) << sc[SC_TIB]
    syns = ring[base:base + sc[SC_SLOT_LEN]]
    if sc[SC_MODEL] == MODEL_LIF:
        n_spikes = _lif.lif_tick(params, syn, state, syns, rb_shifts, sc[SC_N_STEPS], rec,
                                 spiked)
    elif sc[SC_MODEL] == MODEL_LIF_COND:
        n_spikes = _lif_cond.lif_cond_tick(params, syn, state, syns, rb_shifts,
                                           sc[SC_N_STEPS], rec, spiked)
    else:
        n_spikes = _izk.izk_tick(params, syn, state, syns, rb_shifts, sc[SC_N_STEPS], rec,
                                 spiked)
    if n_spikes and sc[SC_HAS_KEY]:
        m = _spike_keys(spiked, keys, t & sc[SC_COLOUR_MASK], out_keys[pos:])
        k[K_SENT] += m
        pos += m
    mask = _neuron_record(t, rec, spiked, var_meta, var_idx, var_buf, bf_meta, bf_idx,
                          bf_buf)
    nv = var_meta.shape[1]
    for j in range(nv):
        if mask & (1 << j):
            channel_append(buf, cb, meta, j, var_buf[j], 1 + var_meta[4, j])
    if mask & (1 << nv):
        channel_append(buf, cb, meta, nv, bf_buf, sc[SC_BF_REC_WORDS])
    tk[TK_TICKS] += 1
    tk[TK_LAST] = t
    return pos


# ---------------------------------------------------------------------------
# numba: synaptic matrix indexing (initialisation)
# ---------------------------------------------------------------------------

@njit(cache=True)
def _scan_rows(mat, off_w, stride, n_rows, row_length, n_neurons, ib, n_types, junk_mask,
               counts, err):
    """Check each static row of one block; counts[r] = num_fixed. 0 = fine, else a code
    with err = (row, value, synapse)."""
    index_mask = (np.int64(1) << ib) - 1
    for r in range(n_rows):
        base = off_w + r * stride
        p = mat[base]
        nf = mat[base + 1]
        npc = mat[base + 2]
        err[0] = r
        if p != 0:
            err[1] = p
            return 1
        if npc != 0:
            err[1] = npc
            return 2
        if nf > row_length:
            err[1] = nf
            return 3
        for s in range(nf):
            w = mat[base + 3 + s]
            err[1] = w
            err[2] = s
            if (w & index_mask) >= n_neurons:
                return 4
            if ((w >> ib) & 1) >= n_types:
                return 5
            if w & junk_mask:
                return 6
        counts[r] = nf
    return 0


@njit(cache=True)
def _copy_rows(mat, off_w, stride, n_rows, row_off, first_row, row_words):
    for r in range(n_rows):
        a = row_off[first_row + r]
        nf = row_off[first_row + r + 1] - a
        base = off_w + r * stride + 3
        for s in range(nf):
            row_words[a + s] = mat[base + s]


_ROW_ERRORS = {
    1: "has a plastic region of {v} words (plastic/STDP synapses are not supported)",
    2: "has {v} plastic control half-words (plastic synapses are not supported)",
    3: "says {v} fixed synapses, more than its row length",
    4: "synapse {s} (word 0x{v:08x}) targets neuron {idx}, but the core has {n}",
    5: "synapse {s} (word 0x{v:08x}) has a synapse type beyond the 2 exponential types",
    6: "synapse {s} (word 0x{v:08x}) has bits set between its delay field and its weight "
       "(inconsistent delay bits)",
}


# ---------------------------------------------------------------------------
# Chip-side access to the data-spec regions and FEC recording channels
# ---------------------------------------------------------------------------

class RegionReader:
    """Named, checked access to a tick kernel's regions (on top of
    :meth:`TickKernel.region_table`): every error names the region."""

    def __init__(self, kernel, names):
        self.mem = kernel.core.chip.mem
        self.names = names
        self.table = kernel.region_table()

    def label(self, rid):
        return f"region {int(rid)} ({self.names.get(int(rid), '?')})"

    def present(self, rid) -> bool:
        d = self.table[int(rid)]
        return d.pointer != 0 and d.n_words != 0

    def pointer(self, rid, required=True) -> int:
        d = self.table[int(rid)]
        if d.pointer == 0 and required:
            raise KernelError(f"{self.label(rid)} has no pointer in the region table")
        return d.pointer

    def read_reserved(self, rid, n_bytes) -> bytes:
        """A region the host reserved and an expander wrote (its table entry says 0
        words, as sPyNNaker 7.4.1 leaves NEURON_PARAMS and NEURON_RECORDING)."""
        d = self.table[int(rid)]
        if d.pointer == 0:
            raise KernelError(f"{self.label(rid)} has no pointer in the region table")
        try:
            return self.mem.read(d.pointer, n_bytes)
        except MemoryFault as e:
            raise KernelError(f"{self.label(rid)}: {e}") from None

    def read_or_reserved(self, rid, n_bytes):
        """The region as written (n_words > 0), else ``n_bytes`` (an int or a function
        of this reader) from its pointer."""
        if self.present(rid):
            return self.read(rid)
        return self.read_reserved(rid, n_bytes if isinstance(n_bytes, int) else n_bytes(self))

    def parse_or_reserved(self, rid, n_bytes, fn, *args, **kw):
        data = self.read_or_reserved(rid, n_bytes)
        try:
            return fn(data, *args, **kw)
        except ProtocolError as e:
            raise KernelError(f"{self.label(rid)}: {e}") from None

    def read(self, rid, required=True):
        d = self.table[int(rid)]
        if d.pointer == 0 or d.n_words == 0:
            if required:
                raise KernelError(f"{self.label(rid)} is missing (pointer 0x{d.pointer:08x}, "
                                  f"{d.n_words} words)")
            return None
        try:
            data = self.mem.read(d.pointer, 4 * d.n_words)
        except MemoryFault as e:
            raise KernelError(f"{self.label(rid)}: {e}") from None
        try:
            L.verify_region(int(rid), d, data)
        except ProtocolError as e:
            raise KernelError(f"{self.label(rid)}: {e}") from None
        return data

    def parse(self, rid, fn, *args, required=True, **kw):
        data = self.read(rid, required)
        if data is None:
            return None
        try:
            return fn(data, *args, **kw)
        except ProtocolError as e:
            raise KernelError(f"{self.label(rid)}: {e}") from None


def neuron_recording_bytes(rd, rid, n: int) -> int:
    """Size of a NEURON_RECORDING region from its first two words (n_vars, n_bitfield)."""
    head = np.frombuffer(rd.read_reserved(rid, 8), "<u4")
    n_vars, n_bf = (min(int(v), 64) for v in head)
    iw = (n + 1) // 2
    return 4 * (2 + n_vars * (3 + iw) + n_bf * (2 + iw))


def circular_buffer_capacity(size: int) -> int:
    """Usable entries of spinn_common ``circular_buffer_initialize(size)``."""
    real = 1 if size <= 1 else 1 << (int(size) - 1).bit_length()
    return real - 1


# ---------------------------------------------------------------------------
# The kernel
# ---------------------------------------------------------------------------

_REGION_NAMES = {int(r): r.name.lower().replace("_", " ") for r in R}


class NeuronCore(RecordingKernel):
    """Common part of the IF_curr_exp / IF_cond_exp / IZK_curr_exp cores (see the module
    docstring)."""

    name = "?"
    model = "?"
    recordables = L.LIF_RECORDABLES
    rec_rows = ()
    #: NEURON_PARAMS words per neuron (docs/regions.md)
    neuron_param_words = L.NEURON_WORDS_PER_NEURON
    max_neurons = L.MAX_NEURONS_PER_CORE
    provenance_region = R.PROVENANCE_DATA
    provenance_fields = L.NEURON_PROVENANCE_FIELDS

    def __init__(self, core):
        super().__init__(core)
        self.k = np.zeros(N_K, dtype=np.int64)
        self.k[K_LAST_ROW] = -1

    # --- model hooks -----------------------------------------------------------
    def _model_initialise(self, words, n):
        raise NotImplementedError

    # --- initialise --------------------------------------------------------------
    def initialise(self):
        core = self.core
        self.load_system_region(R.SYSTEM)
        rd = RegionReader(self, _REGION_NAMES)
        self.mem = rd.mem

        cp = rd.parse(R.CORE_PARAMS, L.parse_core_params, self.max_neurons)
        n = cp.n_neurons
        # sPyNNaker's binaries find NEURON_PARAMS / NEURON_RECORDING as the neuron
        # expander wrote them, in regions reserved without a size (docs/spynnaker.md)
        self.fec = bool(getattr(core, "binary", None))
        if self.fec:
            words = rd.parse_or_reserved(R.NEURON_PARAMS, 4 * (1 + n * self.neuron_param_words),
                                         L.parse_neuron_params, n, self.neuron_param_words)
        else:
            words = rd.parse(R.NEURON_PARAMS, L.parse_neuron_params, n,
                             self.neuron_param_words)
        try:
            self.neurons = self._model_initialise(words, n)
        except ValueError as e:
            raise KernelError(f"{rd.label(R.NEURON_PARAMS)}: {e}") from None
        n_cs = rd.parse(R.CURRENT_SOURCE_PARAMS, L.parse_current_source_params,
                        required=False) or 0
        if n_cs:
            raise KernelError(f"{rd.label(R.CURRENT_SOURCE_PARAMS)}: {n_cs} current sources "
                              "(current sources are not supported)")
        for rid in (R.CONNECTOR_BUILDER, R.NEURON_BUILDER):
            if rd.present(rid) and not self.fec:        # sPyNNaker ran its expanders
                raise KernelError(f"{rd.label(rid)} has data: on-chip generation (the "
                                  "synapse/neuron expander) is not emulated; write the "
                                  "matrix and parameters from the host")
        sp = rd.parse(R.SYNAPSE_PARAMS, L.parse_synapse_params)
        if (1 << sp.log_n_neurons) != cp.n_neurons_peak:
            raise KernelError(f"synapse params log_n_neurons {sp.log_n_neurons} (peak "
                              f"{1 << sp.log_n_neurons}) disagrees with core params "
                              f"n_neurons_peak {cp.n_neurons_peak}")
        if sp.ring_buffer_shifts != cp.ring_buffer_shifts:
            raise KernelError(f"ring-buffer shifts differ: core params {cp.ring_buffer_shifts}"
                              f", synapse params {sp.ring_buffer_shifts}")

        self.n = n
        self.n_peak = cp.n_neurons_peak
        self.has_key = cp.has_key
        self.keys = cp.keys.astype(np.uint32)
        self.colour_mask = (1 << cp.n_colour_bits) - 1
        self.rb_shifts = np.array(cp.ring_buffer_shifts, dtype=np.uint32)
        self.syn_params = sp
        self.n_delay_slots = sp.n_delay_slots
        self.delay_mask = sp.n_delay_slots - 1
        self.tib = sp.log_n_neurons + sp.log_n_synapse_types
        self.slot_len = sp.n_synapse_types << sp.log_n_neurons
        self.ring = np.zeros(1 << sp.ring_buffer_bits, dtype=np.uint16)
        self.capacity = circular_buffer_capacity(sp.incoming_spike_buffer_size)
        cf = np.zeros(N_CF, dtype=np.int64)
        cf[CF_TIB] = self.tib
        cf[CF_DELAY_MASK] = self.delay_mask
        cf[CF_DMS] = self.delay_mask << self.tib
        cf[CF_RB_MASK] = self.ring.size - 1
        cf[CF_CAPACITY] = self.capacity
        self.cf = cf

        self._load_synapses(rd, sp, n)
        self._setup_recording(rd, n)
        rd.pointer(R.PROVENANCE_DATA)
        self.check_output_region(R.PROVENANCE_DATA, rd.label(R.PROVENANCE_DATA))

        self.rec = self.neurons.new_record()
        self.spiked = self.neurons.new_spiked()
        self.send_buf = np.zeros(n * max(1, self.neurons.n_steps), dtype=np.uint32)
        sc = np.zeros(N_SC, np.int64)
        sc[SC_MODEL] = self.model_id
        sc[SC_N_STEPS] = self.neurons.n_steps
        sc[SC_DELAY_MASK] = self.delay_mask
        sc[SC_TIB] = self.tib
        sc[SC_SLOT_LEN] = self.slot_len
        sc[SC_HAS_KEY] = int(bool(self.has_key))
        sc[SC_COLOUR_MASK] = self.colour_mask
        sc[SC_PPT_CHANNEL] = -1 if self.ppt_channel is None else self.ppt_channel
        sc[SC_BF_REC_WORDS] = self.bf_rec_words
        self.sc = sc
        self._warm_up()
        self._initialised = True
        rates = "/".join(str(int(r)) for r in self.var_rate) + f"/{int(self.bf_rate[0])}"
        core.log(f"{self.name}: {n} neurons (peak {self.n_peak}), {sp.n_synapse_types} "
                 f"synapse types, shifts {list(cp.ring_buffer_shifts)}, "
                 f"{self.n_delay_slots} delay slots, {len(self.pt_key)} pop-table entries, "
                 f"{self.n_rows} rows, {self.row_words.size} synapses, "
                 f"key {'0x%08x' % int(self.keys[0]) if self.has_key else 'none'}, "
                 f"recording {'/'.join(self.recordables[:self.var_rate.size])}/spikes "
                 f"every {rates} ticks\n")

    #: the arrays a worker's batch moves into its arenas (``spinn_emu.core.batch``), in
    #: :func:`neuron_core_tick`'s order, then what spike processing (:func:`_receive`) needs
    batch_fields = ("sc", "neurons.params", "neurons.syn", "neurons.state", "ring",
                    "rb_shifts", "keys", "rec", "spiked", "var_meta", "var_idx", "var_buf",
                    "bf_meta", "bf_idx", "bf_buf", "k", "tk", "recording.backing",
                    "recording.cb", "recording.meta", "pt", "al", "row_off", "row_words",
                    "cf", "in_buf")

    def tick_args(self):
        """The arrays :func:`neuron_core_tick` takes after ``t``."""
        m, rc = self.neurons, self.recording
        return (self.sc, m.params, m.syn, m.state, self.ring, self.rb_shifts, self.keys,
                self.rec, self.spiked, self.var_meta, self.var_idx, self.var_buf,
                self.bf_meta, self.bf_idx, self.bf_buf, self.k, self.tk, rc.backing, rc.cb,
                rc.meta)

    def rebound(self):
        """A batch moved the arrays in ``batch_fields``: re-point what views them."""
        self.recording.repin()
        (self.pt_key, self.pt_mask, self.pt_start, self.pt_count, self.pt_ncb,
         self.pt_core_mask, self.pt_shift, self.pt_nn) = self.pt
        self.al_valid, self.al_base, self.al_nrows = self.al
        self.var_src, self.var_rate, self.var_count, self.var_inc, self.var_nrec = self.var_meta
        self.bf_rate, self.bf_count, self.bf_inc, self.bf_nrec, self.bf_nwords = (
            self.bf_meta[i:i + 1] for i in range(5))

    def _warm_up(self):
        """Load the per-tick numba functions now (from numba's cache), not in the first
        tick: a real-time run must not start tens of ms late. They run on copies."""
        args = list(self.tick_args())
        args[-3] = np.zeros(1, np.uint8)     # not the recording's (large) backing: with
        args = [a.copy() for a in args]      # no channel space nothing is written
        args[-1][:] = 0
        neuron_core_tick(0, *args, self.send_buf.copy(), 0)
        _receive(np.int64(0), *as_rows([]), self.pt, self.al, self.row_off, self.row_words,
                 self.ring.copy(), self.cf, self.k.copy(), self.in_buf)
        from spinn_emu.core.batch import warm_up
        warm_up()

    def _load_synapses(self, rd, sp, n):
        pt = rd.parse(R.POPULATION_TABLE, L.parse_pop_table, required=False)
        mat_raw = rd.read(R.SYNAPTIC_MATRIX, required=False)
        if mat_raw is None and self.fec and rd.table[int(R.SYNAPTIC_MATRIX)].pointer:
            # reserved for the synapse expander: as far as the next region
            gap = self.region_gap_words(int(R.SYNAPTIC_MATRIX))
            mat_raw = rd.read_reserved(R.SYNAPTIC_MATRIX, 4 * gap) if gap else None
        mat = (np.frombuffer(mat_raw, dtype="<u4").astype(np.int64) if mat_raw is not None
               else np.zeros(0, dtype=np.int64))
        if pt is None:
            pt = L.parse_pop_table(L.build_pop_table([], []))
        n_items = pt.addr_valid.size
        al_base = np.zeros(n_items, dtype=np.int64)
        al_nrows = np.zeros(n_items, dtype=np.int64)
        # rows a spike can address in each item: n_neurons * (core_mask + 1), cut at the
        # start of the next block (blocks do not overlap) or at the end of the matrix
        max_rows = np.zeros(n_items, dtype=np.int64)
        for e in range(len(pt)):
            s, c = int(pt.start[e]), int(pt.count[e])
            max_rows[s:s + c] = int(pt.n_neurons[e]) * (int(pt.core_mask[e]) + 1)
        offs = sorted(set(int(o) for o in pt.addr_offset[pt.addr_valid]))
        ends = {o: (offs[i + 1] if i + 1 < len(offs) else 4 * mat.size)
                for i, o in enumerate(offs)}
        blocks = {}                      # (offset, row_length, n_rows) -> first row
        order = []
        for j in range(n_items):
            if not pt.addr_valid[j]:
                continue
            off, rl = int(pt.addr_offset[j]), int(pt.addr_row_length[j])
            if off >= 4 * mat.size:
                raise KernelError(f"{rd.label(R.POPULATION_TABLE)}: address item {j} points at "
                                  f"offset {off}, beyond the {4 * mat.size}-byte synaptic matrix")
            stride = rl + L.SYNAPSE_ROW_HEADER_WORDS
            fit = (ends[off] - off) // 4 // stride
            nrows = min(int(max_rows[j]), fit)
            if nrows == 0:
                raise KernelError(f"{rd.label(R.SYNAPTIC_MATRIX)}: the block at offset {off} "
                                  f"(row length {rl}) has no room for one {4 * stride}-byte row")
            key = (off, rl, nrows)
            if key not in blocks:
                blocks[key] = None
                order.append(key)
            al_nrows[j] = nrows
        # pass 1: check every row, count its synapses
        n_rows_total = sum(k[2] for k in order)
        counts = np.zeros(n_rows_total, dtype=np.int64)
        err = np.zeros(3, dtype=np.int64)
        ib = sp.log_n_neurons
        ring_bits = sp.ring_buffer_bits
        junk = ((1 << 16) - 1) & ~((1 << (ring_bits + 1)) - 1)
        first = 0
        for key in order:
            off, rl, nrows = key
            blocks[key] = first
            code = _scan_rows(mat, off // 4, rl + 3, nrows, rl, n, ib,
                              sp.n_synapse_types, junk, counts[first:first + nrows], err)
            if code:
                v, s = int(err[1]), int(err[2])
                why = _ROW_ERRORS[code].format(v=v & 0xFFFFFFFF, s=s,
                                               idx=v & ((1 << ib) - 1), n=n)
                raise KernelError(f"{rd.label(R.SYNAPTIC_MATRIX)}: row {int(err[0])} of the "
                                  f"block at offset {off} {why}")
            first += nrows
        row_off = np.zeros(n_rows_total + 1, dtype=np.int64)
        np.cumsum(counts, out=row_off[1:])
        row_words = np.zeros(int(row_off[-1]), dtype=np.uint32)     # the rows' words, compact
        for key in order:
            off, rl, nrows = key
            _copy_rows(mat, off // 4, rl + 3, nrows, row_off, blocks[key], row_words)
        for j in range(n_items):
            if pt.addr_valid[j]:
                key = (int(pt.addr_offset[j]), int(pt.addr_row_length[j]), int(al_nrows[j]))
                al_base[j] = blocks[key]
        # one array per table (one numba argument each), the names are views of its rows
        self.pt = np.array([pt.key, pt.mask, pt.start, pt.count, pt.n_colour_bits,
                            pt.core_mask, pt.mask_shift, pt.n_neurons],
                           dtype=np.int64).reshape(8, len(pt.key))
        (self.pt_key, self.pt_mask, self.pt_start, self.pt_count, self.pt_ncb,
         self.pt_core_mask, self.pt_shift, self.pt_nn) = self.pt
        self.al = np.array([pt.addr_valid.astype(bool), al_base, al_nrows],
                           dtype=np.int64).reshape(3, n_items)
        self.al_valid, self.al_base, self.al_nrows = self.al
        self.cf[CF_PT_ORDERED] = pop_table_ordered(self.pt_key, self.pt_mask)
        self.in_buf = np.zeros((4, max(self.capacity, 1)), dtype=np.int64)
        self.row_off = row_off
        self.row_words = row_words
        self.n_rows = n_rows_total

    def _setup_recording(self, rd, n):
        if self.fec:
            mvars, bvars = rd.parse_or_reserved(
                R.NEURON_RECORDING, lambda r: neuron_recording_bytes(r, R.NEURON_RECORDING, n),
                L.parse_neuron_recording, n, len(self.rec_rows))
        else:
            mvars, bvars = rd.parse(R.NEURON_RECORDING, L.parse_neuron_recording, n,
                                    len(self.rec_rows))
        nv = len(mvars)
        # the per-variable words live in one array (one numba argument), the names are views
        self.var_meta = np.zeros((5, nv), dtype=np.int64)
        self.var_src, self.var_rate, self.var_count, self.var_inc, self.var_nrec = self.var_meta
        self.var_src[:] = self.rec_rows[:nv]
        self.var_rate[:] = [v.rate for v in mvars]
        self.var_inc[:] = self.var_rate != 0
        self.var_count[:] = np.where(self.var_rate != 0, self.var_rate, 2)
        self.var_nrec[:] = [v.n_recording for v in mvars]
        self.var_idx = np.array([v.indices for v in mvars], dtype=np.int64).reshape(nv, n)
        self.var_buf = np.zeros((nv, 2 + n), dtype=np.int32)
        b = bvars[0]
        self.bf_meta = np.array([b.rate, b.rate if b.rate else 2, int(b.rate != 0),
                                 b.n_recording, L.bit_field_words(b.n_recording + 1)],
                                dtype=np.int64)
        self.bf_rate, self.bf_count, self.bf_inc, self.bf_nrec, self.bf_nwords = (
            self.bf_meta[i:i + 1] for i in range(5))
        self.bf_idx = b.indices.astype(np.int64)
        self.bf_buf = np.zeros(1 + int(self.bf_nwords[0]), dtype=np.uint32)
        self.bf_rec_words = 1 + L.bit_field_words(b.n_recording)
        # channels: matrix vars, spikes, then sPyNNaker's packets-per-timestep if reserved
        self.recording = RecordingChannels(self.core, rd, R.RECORDING, nv + 1)
        self.ppt_channel = nv + 1 if self.recording.enabled(nv + 1) else None

    # --- per tick ----------------------------------------------------------------
    def tick(self, t, out):
        m = neuron_core_tick(t, *self.tick_args(), self.send_buf, 0)
        if m:
            out.send(self.send_buf[:m].copy())

    def receive(self, t, keys, payloads, has_payload):
        if len(keys) == 0:
            return
        _receive(np.int64(t), *as_rows(keys, payloads, has_payload), self.pt, self.al,
                 self.row_off, self.row_words, self.ring, self.cf, self.k, self.in_buf)

    def _commit(self):
        pass                        # neuron_core_tick records as it goes

    # --- FEC binaries: state to SDRAM at a pause, back at a resume -----------------
    #: (state row, word of the neuron's struct) of what ``neuron_impl_store_neuron_parameters``
    #: writes back, and the words before/of the synapse block (set per model)
    state_words = ()
    neuron_struct_words = 9
    pre_synapse_words = 10          # per neuron, before the synapse structs

    def _neuron_words_size(self):
        return 4 * (1 + self.n * self.neuron_param_words)

    def pause(self, t):
        super().pause(t)
        if getattr(self, "fec", False) and self._initialised:
            self._store_state()

    def _store_state(self):
        """``neuron_pause``: the state variables into NEURON_PARAMS in the host's layout
        (what the host reads back, and what the next resume loads)."""
        from spinn_emu.memory import MemoryFault
        addr = self.region_table()[int(R.NEURON_PARAMS)].pointer
        n = self.n
        try:
            words = np.frombuffer(self.core.chip.mem.read(addr, self._neuron_words_size()),
                                  "<u4").copy()
        except MemoryFault:
            return
        st = self.neurons.state
        for row, w in self.state_words:
            words[1 + np.arange(n) * self.neuron_struct_words + w] = st[row].astype(np.uint32)
        syn = 1 + n * self.pre_synapse_words + np.arange(n) * 5
        words[syn + 1] = st[self.s_isyn_exc].astype(np.uint32)
        words[syn + 3] = st[self.s_isyn_inh].astype(np.uint32)
        self.core.chip.mem.write(addr, words.astype("<u4").tobytes())

    def run_started(self):
        """``neuron_resume``: every run after the first reloads NEURON_PARAMS (the state
        stored at the pause, or what the host wrote there, e.g. at a reset)."""
        super().run_started()
        if not getattr(self, "fec", False) or not self._initialised:
            return
        self._runs = getattr(self, "_runs", 0) + 1
        if self._runs == 1:
            return
        try:
            words = np.frombuffer(self.core.chip.mem.read(
                self.region_table()[int(R.NEURON_PARAMS)].pointer, self._neuron_words_size()),
                "<u4")
            fresh = self._model_initialise(words, self.n)
        except Exception as e:          # a bad rewrite: keep running on the old state
            self.core.log(f"{self.name}: neuron parameters not reloaded: {e}\n")
            return
        m = self.neurons
        np.copyto(m.params, fresh.params)      # in place: a batch may hold these arrays
        np.copyto(m.syn, fresh.syn)
        np.copyto(m.state, fresh.state)

    def _stop_counts(self):
        return f"{int(self.k[K_SENT])} spikes sent, {int(self.k[K_SPIKES_RX])} received"

    # --- provenance ----------------------------------------------------------------
    def provenance(self) -> dict:
        k = self.k
        return dict(
            **self.timer_provenance(),
            current_timer_tick=self.last_tick, earliest_send=0, latest_send=0xFFFFFFFF,
            n_pre_synaptic_events=k[K_PRE_SYN], n_saturations=k[K_SAT],
            n_ghost_searches=k[K_GHOST], n_invalid_pop_table_hits=k[K_INVALID],
            n_skipped_synapses=k[K_SKIPPED], n_late_spikes=k[K_LATE],
            max_late_spike=k[K_MAX_LATE], n_buffer_overflows=k[K_OVERFLOW],
            n_dmas_complete=k[K_DMAS], n_spikes_processed=k[K_PROCESSED],
            n_late_packets=0, max_size_input_buffer=k[K_MAX_FILL],
            max_background_queued=1 if self.ticks_run else 0, n_background_overloads=0,
            ticks_run=self.ticks_run, packets_received=k[K_PACKETS],
            spikes_received=k[K_SPIKES_RX], spikes_late=k[K_LATE_TOTAL],
            rows_out_of_range=k[K_OOR], spikes_sent=k[K_SENT])


class LifNeuronCore(NeuronCore):
    """IF_curr_exp core, kernel name ``lif``."""
    name = "lif"
    recordables = L.LIF_RECORDABLES
    rec_rows = (_lif.REC_V, _lif.REC_EXC, _lif.REC_INH)
    model_id = MODEL_LIF
    state_words = ((_lif.S_V, 0), (_lif.S_REFRACT, 7))     # V, refract_timer
    s_isyn_exc, s_isyn_inh = _lif.S_ISYN_EXC, _lif.S_ISYN_INH

    def _model_initialise(self, words, n):
        return _lif.lif_initialise(words, n)


class IzkNeuronCore(NeuronCore):
    """IZK_curr_exp core, kernel name ``izk`` (records v, gsyn_exc, gsyn_inh, and u as
    our optional 4th variable)."""
    name = "izk"
    recordables = L.IZK_RECORDABLES
    rec_rows = (_izk.REC_V, _izk.REC_EXC, _izk.REC_INH, _izk.REC_U)
    model_id = MODEL_IZK
    state_words = ((_izk.S_V, 4), (_izk.S_U, 5), (_izk.S_THIS_H, 8))   # V, U, next_h
    s_isyn_exc, s_isyn_inh = _izk.S_ISYN_EXC, _izk.S_ISYN_INH

    def _model_initialise(self, words, n):
        return _izk.izk_initialise(words, n)


class LifCondNeuronCore(NeuronCore):
    """IF_cond_exp core, kernel name ``lif_cond``: records v and, as gsyn_exc / gsyn_inh,
    the conductances G = g >> 10 (µS), as sPyNNaker does (tests/golden/README.md §7)."""
    name = "lif_cond"
    recordables = L.LIF_COND_RECORDABLES
    rec_rows = (_lif_cond.REC_V, _lif_cond.REC_EXC, _lif_cond.REC_INH)
    model_id = MODEL_LIF_COND
    neuron_param_words = L.LIF_COND_WORDS_PER_NEURON
    state_words = ((_lif_cond.S_V, 0), (_lif_cond.S_REFRACT, 7))
    s_isyn_exc, s_isyn_inh = _lif_cond.S_ISYN_EXC, _lif_cond.S_ISYN_INH
    pre_synapse_words = 12          # LIF 9, input type 2, threshold 1

    def _model_initialise(self, words, n):
        return _lif_cond.lif_cond_initialise(words, n)
