"""What the recording kernels (lif / izk neuron cores, poisson source) share.

:class:`RecordingKernel` is a :class:`~spinn_emu.core.tick_kernel.TickKernel` that

* stages the records of one tick (``_pending``) and commits them to its recording channels
  in :meth:`_commit`, at the end of every tick and before it pauses or stops;
* writes its provenance region (``provenance_region``, words in ``provenance_fields``
  order) when the run pauses and when it stops, and then logs a one-line summary;
* counts ``ticks_run`` and remembers ``last_tick`` (:meth:`tick_done`).

A subclass sets ``_initialised`` once its regions are loaded, and implements
:meth:`_commit`, :meth:`provenance` (starting from :meth:`timer_provenance`) and
:meth:`_stop_counts`.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from spinn_emu.core.app_core import KernelError
from spinn_emu.core.tick_kernel import TickKernel, check_output
from spinn_emu.memory import MemoryFault
from spinn_emu.protocol import regions as L

# RecordingChannels.meta columns
CH_SPACE = 0
CH_SIZE = 1
CH_MISSING = 2


@njit(cache=True, inline="always")
def put_word(buf, off, w):
    buf[off] = w & 0xFF
    buf[off + 1] = (w >> 8) & 0xFF
    buf[off + 2] = (w >> 16) & 0xFF
    buf[off + 3] = (w >> 24) & 0xFF


@njit(cache=True)
def channel_append(buf, cb, meta, i, src, n):
    """``recording_record`` of ``n`` words ``src[:n]`` on channel ``i``: append them to
    its pinned buffer (``buf[cb[1 + i]:]``) and update the header's size word (at
    ``buf[cb[0] + 8 + 12 i]``), or flag the channel as missing data when it is full.
    Allocation-free."""
    space = meta[i, CH_SPACE]
    if space == 0:
        return False
    size = meta[i, CH_SIZE]
    hs = cb[0] + 8 + 12 * i
    if size + 4 * n > space:
        if meta[i, CH_MISSING] == 0:
            meta[i, CH_MISSING] = 1
            put_word(buf, hs, (size & 0x7FFFFFFF) | (np.int64(1) << 31))
        return False
    o = cb[1 + i] + size
    for j in range(n):
        put_word(buf, o + 4 * j, np.int64(src[j]) & 0xFFFFFFFF)
    size += 4 * n
    meta[i, CH_SIZE] = size
    put_word(buf, hs, (size & 0x7FFFFFFF) | (meta[i, CH_MISSING] << 31))
    return True


@njit(cache=True)
def channel_append_pair(buf, cb, meta, i, w0, w1):
    """:func:`channel_append` of the two words ``w0, w1`` (no array needed)."""
    space = meta[i, CH_SPACE]
    if space == 0:
        return False
    size = meta[i, CH_SIZE]
    hs = cb[0] + 8 + 12 * i
    if size + 8 > space:
        if meta[i, CH_MISSING] == 0:
            meta[i, CH_MISSING] = 1
            put_word(buf, hs, (size & 0x7FFFFFFF) | (np.int64(1) << 31))
        return False
    o = cb[1 + i] + size
    put_word(buf, o, np.int64(w0) & 0xFFFFFFFF)
    put_word(buf, o + 4, np.int64(w1) & 0xFFFFFFFF)
    size += 8
    meta[i, CH_SIZE] = size
    put_word(buf, hs, (size & 0x7FFFFFFF) | (meta[i, CH_MISSING] << 31))
    return True


class RecordingChannels:
    """FEC ``recording.c`` channels: the header region lists ``{space, size|missing<<31,
    data}`` per channel; the core allocates each buffer from the SDRAM heap (app_id, no
    tag) unless the host already put a pointer there. Unlike FEC we keep ``size`` current
    after every append, so the host can read the buffers during a run.

    While the kernel lives, the header and each buffer are *pinned* SDRAM
    (:meth:`spinn_emu.memory.Memory.pin`): pieces of one u8 array, ``backing``
    (the header at ``cb[0]``, channel i at ``cb[1 + i]``), through which every client
    access goes and which the compiled tick (:func:`channel_append`) appends to
    directly. ``meta`` rows: space, size, missing per channel. A worker's batch of
    cores may move ``backing`` into its arena (:meth:`repin`). :meth:`release` puts
    the bytes back into plain SDRAM."""

    def __init__(self, core, reader, rid, n_needed):
        self.mem = reader.mem
        self.addr = reader.pointer(rid)
        chans = reader.parse(rid, L.parse_recording_header)
        check_output(core, self.addr, 4 + 12 * len(chans), reader.label(rid))
        if len(chans) < n_needed:
            raise KernelError(f"{reader.label(rid)}: {len(chans)} recording channels, "
                              f"{n_needed} needed")
        self.meta = np.zeros((len(chans), 3), np.int64)
        self.data = []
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
            self.meta[i, CH_SPACE] = ch.space
            self.data.append(data)
            self._write_header(i)
        # one backing array: the header, then each channel's buffer
        hn = 4 + 12 * len(chans)
        spaces = self.meta[:, CH_SPACE].tolist()
        self.cb = np.cumsum([0, hn] + spaces[:-1], dtype=np.int64) if chans else \
            np.zeros(1, np.int64)
        self.backing = np.zeros(hn + sum(spaces), np.uint8)   # untouched: not resident
        self._pinned = []                # (address, offset in backing, bytes)
        try:
            self._pin(self.addr, 0, hn, reader.label(rid))
            for i, (d, sp) in enumerate(zip(self.data, spaces)):
                if sp:
                    self._pin(d, int(self.cb[1 + i]), sp, f"recording channel {i}")
        except KernelError:
            self.release()
            raise

    def _pin(self, addr, off, n, what):
        try:
            self.mem.pin(addr, n, into=self.backing[off:off + n])
        except MemoryFault:
            raise KernelError(f"{what} at 0x{addr:08x} ({n} bytes) is not plain SDRAM or "
                              "overlaps another recording buffer or header") from None
        self._pinned.append((addr, off, n))

    def repin(self):
        """``backing`` was replaced (by a copy of its bytes): map the new one."""
        for addr, off, n in self._pinned:
            self.mem.repin(addr, self.backing[off:off + n])

    def release(self):
        """Unpin (the kernel stopped): the bytes stay in SDRAM for the host."""
        for addr, _, _ in self._pinned:
            self.mem.unpin(addr)
        self._pinned = []

    @property
    def space(self):
        return self.meta[:, CH_SPACE].tolist()

    @property
    def size(self):
        return self.meta[:, CH_SIZE].tolist()

    @property
    def missing(self):
        return [bool(m) for m in self.meta[:, CH_MISSING]]

    def enabled(self, i) -> bool:
        return i < len(self.meta) and self.meta[i, CH_SPACE] > 0

    def _write_header(self, i):
        m = self.meta[i]
        ch = L.RecordingChannel(int(m[CH_SPACE]), int(m[CH_SIZE]), bool(m[CH_MISSING]),
                                self.data[i])
        self.mem.write(self.addr + 4 + 12 * i,
                       np.array(L.recording_channel_words(ch), dtype="<u4").tobytes())

    def reset(self):
        """FEC ``recording_reset`` at a resume: the host has read every channel after the
        run, so the next run's records start again at each buffer's start."""
        self.meta[:, CH_SIZE] = 0
        self.meta[:, CH_MISSING] = 0
        for i in range(len(self.meta)):
            self._write_header(i)

    def record(self, i, words) -> bool:
        """``recording_record`` of a uint32/int32 word array (see :func:`channel_append`)."""
        if not self.enabled(i):
            return False
        return channel_append(self.backing, self.cb, self.meta, i, words, words.shape[0])


class RecordingKernel(TickKernel):
    """Base of the kernels that record per tick and write provenance (see the module doc)."""

    #: region id of the provenance region
    provenance_region = None
    #: the provenance words in region order (``regions.*_PROVENANCE_FIELDS``)
    provenance_fields = ()

    def __init__(self, core):
        super().__init__(core)
        self.tk = np.zeros(2, np.int64)      # ticks run, the last tick (numba updates it)
        self._pending = 0
        self._initialised = False

    @property
    def ticks_run(self):
        return int(self.tk[0])

    @property
    def last_tick(self):
        return int(self.tk[1])

    # --- hooks -------------------------------------------------------------------
    def _commit(self):
        """Append the records staged by the last tick to the recording channels."""
        raise NotImplementedError

    def provenance(self) -> dict:
        raise NotImplementedError

    def _stop_counts(self) -> str:
        """The end of the "stopped after N ticks, ..." IOBUF line."""
        raise NotImplementedError

    # --- lifecycle ---------------------------------------------------------------
    def tick_done(self, t):
        """Count tick ``t`` as run (the end of :meth:`tick`)."""
        self.tk[0] += 1
        self.tk[1] = t

    def end_tick(self, t):
        self._commit()

    def run_started(self):
        """A run begins. An FEC binary's host extracts each run's records after it, so
        the channels start empty; so do ours when the SYSTEM region's flags ask for it
        (FLAG_RECORDING_PER_RUN); otherwise they keep every run's records until the host
        reads them (docs/regions.md)."""
        rec = getattr(self, "recording", None)
        if rec is not None and getattr(self, "recording_per_run", False):
            rec.reset()

    def pause(self, t):
        if self._initialised:
            self._commit()
            self._store_provenance()

    def stop(self):
        if self._initialised:
            self._commit()
            self._store_provenance()
            self.core.log(f"{self.name}: stopped after {self.ticks_run} ticks, "
                          f"{self._stop_counts()}\n")
            self._initialised = False
        self.release()

    def release(self):
        """The kernel is gone (stopped, reloaded or failed): unpin its recording."""
        rec = getattr(self, "recording", None)
        if rec is not None:
            rec.release()

    # --- provenance --------------------------------------------------------------
    def timer_provenance(self) -> dict:
        """The timer words every kernel's provenance starts with (FEC's common part)."""
        overruns = int(getattr(self.core, "overruns", 0))
        return dict(
            timer_tic_has_overrun=overruns,
            max_num_timer_tic_overrun=int(getattr(self.core, "max_overrun", min(overruns, 1))))

    def _store_provenance(self):
        p = self.provenance()
        self.write_provenance(self.provenance_region,
                              [int(p.get(f, 0)) for f in self.provenance_fields])
