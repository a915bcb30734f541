"""IF_curr_exp ("lif") and IZK_curr_exp ("izk") cores: sPyNNaker 7.4.1's combined
neuron+synapse application (``c_main.c``, ``neuron.c``, ``synapses.c``,
``spike_processing.c``, ``population_table_binary_search_impl.c``, ``neuron_recording.h``).

Configuration comes from the core's SDRAM regions (vcpu user0 -> data-spec pointer table,
region ids :class:`~spinn_emu.protocol.sdram_layout.PopulationRegion`, layouts in
``docs/regions.md``). Everything is read once in :meth:`NeuronCore.initialise`; the
synaptic rows become numpy arrays, so spike processing never reads SDRAM.

Per tick T (chip-and-kernels §3.4):

* :meth:`tick` -- record the packets of the last tick (sPyNNaker's per-timestep channel),
  transfer ring-buffer slot ``T mod D`` into the synapses and run ``lif_tick``/``izk_tick``
  (the bit-exact kernels of :mod:`.lif` / :mod:`.izk`), send one MC packet per spike with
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

import copy

import numpy as np
from numba import njit

from spinn_emu.core.app_core import KernelError
from spinn_emu.core.tick_kernel import check_output
from spinn_emu.memory import MemoryFault
from spinn_emu.protocol import sdram_layout as L
from spinn_emu.protocol.errors import ProtocolError

from . import izk as _izk
from . import lif as _lif
from .recording import RecordingKernel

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
N_CF = 5


# ---------------------------------------------------------------------------
# numba: spike processing
# ---------------------------------------------------------------------------

@njit(cache=True, inline="always")   # no per-spike call (array arguments, refcounts)
def _find_entry(pt_key, pt_mask, spike):
    """``population_table_position_in_the_master_pop_array``; -1 if no entry matches."""
    imin = 0
    imax = pt_key.shape[0]
    while imin < imax:
        imid = (imax + imin) >> 1
        if (spike & pt_mask[imid]) == pt_key[imid]:
            return imid
        elif pt_key[imid] < spike:
            imin = imid + 1
        else:
            imax = imid
    return -1


@njit(cache=True, inline="always")   # no per-spike call (array arguments, refcounts)
def _process_row(t, colour, colour_mask, r, row_off, row_words, ring, cf, k):
    """``synapses_process_synaptic_row`` + ``process_fixed_synapses`` for row ``r``."""
    colour_delay = ((t & colour_mask) - colour) & colour_mask
    k[K_LATE] += colour_delay & 1
    if colour_delay > k[K_MAX_LATE]:
        k[K_MAX_LATE] = colour_delay
    tib = cf[CF_TIB]
    dms = cf[CF_DMS]
    rb_mask = cf[CF_RB_MASK]
    colour_delay_shifted = colour_delay << tib
    masked_time = ((t - colour_delay) & cf[CF_DELAY_MASK]) << tib
    a = row_off[r]
    b = row_off[r + 1]
    k[K_PRE_SYN] += b - a
    for j in range(a, b):
        w = np.int64(row_words[j])
        d = w & dms
        if d != 0 and d <= colour_delay_shifted:
            k[K_SKIPPED] += 1
            continue
        idx = (w + masked_time) & rb_mask
        acc = np.int64(ring[idx]) + (w >> 16)
        if acc & 0x10000:
            acc = 0xFFFF
            k[K_SAT] += 1
        ring[idx] = acc


@njit(cache=True, inline="always")   # no per-spike call (array arguments, refcounts)
def _process_spike(t, spike, pt_key, pt_mask, pt_start, pt_count, pt_ncb, pt_core_mask,
                   pt_shift, pt_nn, al_valid, al_base, al_nrows, row_off, row_words, ring,
                   cf, k):
    """``population_table_get_first_address`` / ``_get_next_address`` + the rows."""
    pos = _find_entry(pt_key, pt_mask, spike)
    if pos < 0:
        k[K_INVALID] += 1
        return
    ncb = pt_ncb[pos]
    cm = pt_core_mask[pos]
    sh = pt_shift[pos]
    core_index = (spike >> sh) & cm
    local = spike & (~(pt_mask[pos] | (cm << sh)) & 0xFFFFFFFF)
    if ncb > 0:
        colour_mask = (np.int64(1) << ncb) - 1
        colour = local & colour_mask
        nid = (local >> ncb) + core_index * pt_nn[pos]
    else:
        colour_mask = np.int64(0)
        colour = np.int64(0)
        nid = local + core_index * pt_nn[pos]
    if ((t & colour_mask) - colour) & colour_mask:
        k[K_LATE_TOTAL] += 1
    found = False
    start = pt_start[pos]
    for j in range(start, start + pt_count[pos]):
        if not al_valid[j]:
            continue
        found = True
        if nid >= al_nrows[j]:
            k[K_OOR] += 1
            continue
        r = al_base[j] + nid
        k[K_PROCESSED] += 1
        if r != k[K_LAST_ROW]:
            k[K_DMAS] += 1
            k[K_LAST_ROW] = r
        _process_row(t, colour, colour_mask, r, row_off, row_words, ring, cf, k)
    if not found:
        k[K_GHOST] += 1


@njit(cache=True)
def _receive(t, keys, payloads, has_payload, pt, al, row_off, row_words, ring, cf, k):
    """One burst of packets: input buffer (with overflow counting), then every spike.
    ``pt`` rows: the master population table's key, mask, start, count, n_colour_bits,
    core_mask, mask_shift, n_neurons; ``al`` rows: the address list's valid, base row,
    n_rows."""
    pt_key = pt[0]
    pt_mask = pt[1]
    pt_start = pt[2]
    pt_count = pt[3]
    pt_ncb = pt[4]
    pt_core_mask = pt[5]
    pt_shift = pt[6]
    pt_nn = pt[7]
    al_valid = al[0]
    al_base = al[1]
    al_nrows = al[2]
    cap = cf[CF_CAPACITY]
    accepted = np.int64(0)
    k[K_LAST_ROW] = -1           # a new DMA chain: nothing in the row buffer yet
    for p in range(keys.shape[0]):
        k[K_PACKETS] += 1
        k[K_PKT_TICK] += 1
        reps = np.int64(1)
        if has_payload[p] != 0:
            reps = np.int64(payloads[p])
        room = cap - accepted
        take = reps if reps <= room else room
        k[K_OVERFLOW] += reps - take
        if take <= 0:
            continue
        accepted += take
        spike = np.int64(keys[p])
        for _ in range(take):
            _process_spike(t, spike, pt_key, pt_mask, pt_start, pt_count, pt_ncb,
                           pt_core_mask, pt_shift, pt_nn, al_valid, al_base, al_nrows,
                           row_off, row_words, ring, cf, k)
    if accepted > k[K_MAX_FILL]:
        k[K_MAX_FILL] = accepted
    k[K_SPIKES_RX] += accepted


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


class RecordingChannels:
    """FEC ``recording.c`` channels: the header region lists ``{space, size|missing<<31,
    data}`` per channel; the core allocates each buffer from the SDRAM heap (app_id, no
    tag) unless the host already put a pointer there. Unlike FEC we keep ``size`` current
    after every append, so the host can read the buffers during a run."""

    def __init__(self, core, reader, rid, n_needed):
        self.mem = reader.mem
        self.addr = reader.pointer(rid)
        chans = reader.parse(rid, L.parse_recording_header)
        check_output(core, self.addr, 4 + 12 * len(chans), reader.label(rid))
        if len(chans) < n_needed:
            raise KernelError(f"{reader.label(rid)}: {len(chans)} recording channels, "
                              f"{n_needed} needed")
        self.space, self.size, self.data, self.missing = [], [], [], []
        for i, ch in enumerate(chans):
            data = ch.data
            if ch.space and not data:
                heap = getattr(core.chip, "sdram_heap", None)
                data = heap.alloc(ch.space, core.app_id) if heap is not None else 0
                if not data:
                    raise KernelError(f"could not allocate recording channel {i} of "
                                      f"{ch.space} bytes")
            if ch.space:
                check_output(core, data, ch.space, f"recording channel {i}")
            self.space.append(ch.space)
            self.size.append(0)
            self.missing.append(False)
            self.data.append(data)
            self._write_header(i)
        # the per-tick appends go straight to the SDRAM pages when the header and the
        # buffer are plain SDRAM (no device mapped over them): the same bytes as
        # Memory.write, without its address walk
        hdr = self._sdram_offset(self.addr, 4 + 12 * len(chans))
        self._fast = [None if hdr is None or not sp else self._sdram_offset(d, sp)
                      for d, sp in zip(self.data, self.space)]
        self._size_off = [None if hdr is None else hdr + 8 + 12 * i for i in range(len(chans))]

    def _put(self, off, data):
        """Memory._sdram_write(off, data), for the usual case in one line: a write
        within one page that is already held as bytes."""
        o = off & 0xFFF
        if o + len(data) <= 0x1000:
            page = self.mem._pages.get(off >> 12)
            if page.__class__ is bytearray:
                page[o:o + len(data)] = data
                return
        self.mem._sdram_write(off, data)

    def _sdram_offset(self, addr, n):
        try:
            segs = list(self.mem._segments(addr, n))
        except (MemoryFault, AttributeError):
            return None
        if len(segs) == 1 and segs[0][0] == "sdram":
            return segs[0][2]
        return None

    def enabled(self, i) -> bool:
        return i < len(self.space) and self.space[i] > 0

    def _write_header(self, i):
        ch = L.RecordingChannel(self.space[i], self.size[i], self.missing[i], self.data[i])
        self.mem.write(self.addr + 4 + 12 * i,
                       np.array(L.recording_channel_words(ch), dtype="<u4").tobytes())

    def record(self, i, payload) -> bool:
        """``recording_record``: append, or flag the channel as missing data."""
        if not self.enabled(i):
            return False
        n = len(payload)
        if self.size[i] + n > self.space[i]:
            if not self.missing[i]:
                self.missing[i] = True
                self._write_header(i)
            return False
        size = self.size[i] + n
        word = (size & 0x7FFFFFFF) | (int(self.missing[i]) << 31)
        off = self._fast[i]
        if off is not None:
            self._put(off + self.size[i], payload)
            self._put(self._size_off[i], word.to_bytes(4, "little"))
        else:
            self.mem.write(self.data[i] + self.size[i], payload)
            self.mem.write_word(self.addr + 8 + 12 * i, word)
        self.size[i] = size
        return True


def circular_buffer_capacity(size: int) -> int:
    """Usable entries of spinn_common ``circular_buffer_initialize(size)``."""
    real = 1 if size <= 1 else 1 << (int(size) - 1).bit_length()
    return real - 1


# ---------------------------------------------------------------------------
# The kernel
# ---------------------------------------------------------------------------

_REGION_NAMES = {int(r): r.name.lower().replace("_", " ") for r in R}


class NeuronCore(RecordingKernel):
    """Common part of the IF_curr_exp / IZK_curr_exp cores (see the module docstring)."""

    name = "?"
    model = "?"
    recordables = L.LIF_RECORDABLES
    rec_rows = ()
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

    def _model_tick(self, syns):
        raise NotImplementedError

    # --- initialise --------------------------------------------------------------
    def initialise(self):
        core = self.core
        self.load_system_region(R.SYSTEM)
        rd = RegionReader(self, _REGION_NAMES)
        self.mem = rd.mem

        cp = rd.parse(R.CORE_PARAMS, L.parse_core_params, self.max_neurons)
        n = cp.n_neurons
        words = rd.parse(R.NEURON_PARAMS, L.parse_neuron_params, n)
        try:
            self.neurons = self._model_initialise(words, n)
        except ValueError as e:
            raise KernelError(f"{rd.label(R.NEURON_PARAMS)}: {e}") from None
        cs = rd.read(R.CURRENT_SOURCE_PARAMS, required=False)
        if cs is not None and int.from_bytes(cs[:4], "little") != 0:
            raise KernelError(f"{rd.label(R.CURRENT_SOURCE_PARAMS)}: "
                              f"{int.from_bytes(cs[:4], 'little')} current sources "
                              "(current sources are not supported)")
        for rid in (R.CONNECTOR_BUILDER, R.NEURON_BUILDER):
            if rd.present(rid):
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

    def _warm_up(self):
        """Load the per-tick numba functions now (from numba's cache), not in the first
        tick: a real-time run must not start tens of ms late. They run on copies."""
        saved = self.neurons, self.rec, self.spiked
        try:
            self.neurons = copy.deepcopy(saved[0])
            self.rec, self.spiked = saved[1].copy(), saved[2].copy()
            ring = self.ring.copy()
            self._model_tick(ring[:self.slot_len])
            if self.has_key:
                _spike_keys(self.spiked, self.keys, 0, self.send_buf.copy())
            _neuron_record(0, self.rec, self.spiked, self.var_meta.copy(), self.var_idx,
                           self.var_buf.copy(), self.bf_meta.copy(), self.bf_idx,
                           self.bf_buf.copy())
            z = np.zeros(0, dtype=np.uint32)
            _receive(np.int64(0), z, z, np.zeros(0, dtype=np.uint8), self.pt, self.al,
                     self.row_off, self.row_words, ring, self.cf, self.k.copy())
        finally:
            self.neurons, self.rec, self.spiked = saved

    def _load_synapses(self, rd, sp, n):
        pt = rd.parse(R.POPULATION_TABLE, L.parse_pop_table, required=False)
        mat_raw = rd.read(R.SYNAPTIC_MATRIX, required=False)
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
        self.row_off = row_off
        self.row_words = row_words
        self.n_rows = n_rows_total

    def _setup_recording(self, rd, n):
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
        self.ppt_buf = np.zeros(2, dtype="<u4")

    # --- per tick ----------------------------------------------------------------
    def tick(self, t, out):
        self._commit()
        k = self.k
        if self.ppt_channel is not None:
            self.ppt_buf[0] = t & 0xFFFFFFFF
            self.ppt_buf[1] = k[K_PKT_TICK]
            self.recording.record(self.ppt_channel, self.ppt_buf.tobytes())
        k[K_PKT_TICK] = 0
        base = (t & self.delay_mask) << self.tib
        syns = self.ring[base:base + self.slot_len]
        n_spikes = self._model_tick(syns)
        if n_spikes and self.has_key:
            m = _spike_keys(self.spiked, self.keys, t & self.colour_mask, self.send_buf)
            out.send(self.send_buf[:m].copy())
            k[K_SENT] += m
        self._pending = _neuron_record(t, self.rec, self.spiked, self.var_meta, self.var_idx,
                                       self.var_buf, self.bf_meta, self.bf_idx, self.bf_buf)
        self.tick_done(t)

    def receive(self, t, keys, payloads, has_payload):
        keys = np.asarray(keys, dtype=np.uint32)
        if keys.size == 0:
            return
        _receive(np.int64(t), keys, np.asarray(payloads, dtype=np.uint32),
                 np.asarray(has_payload, dtype=np.uint8), self.pt, self.al, self.row_off,
                 self.row_words, self.ring, self.cf, self.k)

    def _commit(self):
        p = self._pending
        if not p:
            return
        self._pending = 0
        nv = self.var_src.size
        for j in range(nv):
            if p & (1 << j):
                self.recording.record(j, self.var_buf[j, :1 + self.var_nrec[j]]
                                      .astype("<i4").tobytes())
        if p & (1 << nv):
            self.recording.record(nv, self.bf_buf[:self.bf_rec_words].astype("<u4").tobytes())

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

    def _model_initialise(self, words, n):
        return _lif.lif_initialise(words, n)

    def _model_tick(self, syns):
        m = self.neurons
        return _lif.lif_tick(m.params, m.syn, m.state, syns, self.rb_shifts, m.n_steps,
                             self.rec, self.spiked)


class IzkNeuronCore(NeuronCore):
    """IZK_curr_exp core, kernel name ``izk`` (records v, gsyn_exc, gsyn_inh, and u as
    our optional 4th variable)."""
    name = "izk"
    recordables = L.IZK_RECORDABLES
    rec_rows = (_izk.REC_V, _izk.REC_EXC, _izk.REC_INH, _izk.REC_U)

    def _model_initialise(self, words, n):
        return _izk.izk_initialise(words, n)

    def _model_tick(self, syns):
        m = self.neurons
        return _izk.izk_tick(m.params, m.syn, m.state, syns, self.rb_shifts, m.n_steps,
                             self.rec, self.spiked)
