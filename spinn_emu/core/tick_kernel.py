"""The interface between the tick engine and a computing kernel.

A *tick kernel* runs in lockstep with every other core of the board (see
``spinn_emu/tick_engine.py``). Per tick T the engine calls, on every chip:

1. ``kernel.tick(T, out)`` for each running core in core order: the timer
   callback (ring buffers into neurons, neuron update, Poisson draws,
   injected events, ...). Packets the core sends go to ``out.send(keys,
   payloads=None)``.
2. routes every packet of the tick across the board, over as many hops as
   its route takes;
3. ``kernel.receive(T, keys, payloads, has_payload)`` for each core that
   packets reached this tick (the order is deterministic): spike processing,
   i.e. master population table, synaptic rows, ring buffers;
4. ``kernel.end_tick(T)`` (recording commit, live output).

Kernels keep their state in numpy arrays and do their per-tick work in numba.
Configuration comes from the core's SDRAM regions (``initialise``); a bad
region raises :class:`spinn_emu.core.app_core.KernelError` and the core goes
to RTE with the reason in its IOBUF.
"""
import numpy as np

from spinn_emu.memory import MemoryFault
from spinn_emu.protocol.errors import ProtocolError


def check_output(core, addr, n, what):
    """Memory a core writes (recording channels, provenance) must lie in an allocated
    block of its chip's SDRAM heap: a host that points it elsewhere (SysRAM, the
    router, SC&MP's own structures) gets RTE with the reason, not that memory
    overwritten."""
    heap = getattr(core.chip, "sdram_heap", None)
    if n and heap is not None and not heap.holds(addr, n):
        from spinn_emu.core.app_core import KernelError
        raise KernelError(f"{what} at 0x{addr:08x} ({n} bytes) is not in an allocated "
                          f"SDRAM block")


class PacketSink:
    """Collects the multicast packets sent by local cores during one tick."""

    def __init__(self):
        self.keys = []
        self.payloads = []         # per send: the payloads, or None (no payload)

    def send(self, keys, payloads=None):
        keys = np.asarray(keys, dtype=np.uint32)
        if keys.size == 0:
            return
        self.keys.append(keys)
        self.payloads.append(None if payloads is None else np.asarray(payloads, dtype=np.uint32))

    def arrays(self):
        """(keys, payloads, has_payload) of everything sent, in sending order."""
        if not self.keys:
            return (np.zeros(0, np.uint32), np.zeros(0, np.uint32), np.zeros(0, np.uint8))
        if len(self.keys) == 1:
            k = self.keys[0]
        else:
            k = np.concatenate(self.keys)
        pls = np.zeros(k.size, np.uint32)
        flags = np.zeros(k.size, np.uint8)
        o = 0
        for keys, p in zip(self.keys, self.payloads):
            n = keys.size
            if p is not None:
                pls[o:o + n] = p
                flags[o:o + n] = 1
            o += n
        return k, pls, flags


class TickKernel:
    """Base class: a kernel the tick engine drives. See the module docstring."""
    name = "?"
    lockstep = True

    def __init__(self, core):
        self.core = core
        self.run_ticks = None          # None: run until stopped
        self.timer_period_us = 1000    # wall-clock us per tick in real time (dt x tsf)
        self.time_scale_factor = 1
        self.fast = False
        self._regions = None

    # --- SDRAM regions (user0 -> data-spec pointer table) ---------------------
    def _error(self, text):
        from spinn_emu.core.app_core import KernelError
        return KernelError(text)

    def region_table(self):
        from spinn_emu.protocol.regions import REGION_TABLE_SIZE, parse_region_table
        if self._regions is None:
            mem = self.core.chip.mem
            user0 = mem.read_word(self.core.vcpu + 112)
            try:
                self._regions = parse_region_table(mem.read(user0, REGION_TABLE_SIZE))
            except (ProtocolError, MemoryFault) as e:
                raise self._error(f"vcpu user0 = 0x{user0:08x}: {e}") from None
        return self._regions

    def region_bytes(self, rid, verify=True):
        """The bytes of region ``rid`` (its n_words words), checksum verified."""
        from spinn_emu.protocol.regions import verify_region
        desc = self.region_table()[rid]
        if not desc.used or desc.n_words == 0:
            raise self._error(f"region {rid} is missing (pointer 0x{desc.pointer:08x}, "
                              f"{desc.n_words} words)")
        try:
            data = self.core.chip.mem.read(desc.pointer, desc.size)
            if verify:
                verify_region(rid, desc, data)
        except (ProtocolError, MemoryFault) as e:
            raise self._error(f"region {rid}: {e}") from None
        return data

    def parse_region(self, rid, parser):
        try:
            return parser(self.region_bytes(rid))
        except ProtocolError as e:
            raise self._error(f"region {rid}: {e}") from None

    def load_system_region(self, rid=0):
        from spinn_emu.protocol.regions import PACING_FAST, parse_system_region
        from spinn_emu.protocol.regions.system import (FLAG_RECORDING_PER_RUN,
                                                       parse_fec_system_region)
        binary = getattr(self.core, "binary", None)
        if binary:      # a real FEC binary's header (docs/spynnaker.md)
            cfg = self.parse_region(rid, lambda raw: parse_fec_system_region(raw, binary))
        else:
            cfg = self.parse_region(rid, lambda raw: parse_system_region(raw, self.name))
        self.timer_period_us = cfg.timer_period_us
        self.time_scale_factor = cfg.time_scale_factor
        self.run_ticks = cfg.run_ticks or None
        self.fast = cfg.pacing == PACING_FAST
        self.recording_per_run = bool(binary) or bool(cfg.flags & FLAG_RECORDING_PER_RUN)
        return cfg

    def check_output(self, addr, n, what):
        check_output(self.core, addr, n, what)

    def check_output_region(self, rid, what=None):
        desc = self.region_table()[rid]
        if desc.used:
            self.check_output(desc.pointer, desc.size, what or f"output region {rid}")

    def user1_region(self):
        """(region id, its words) of the region vcpu ``user1`` names: how sPyNNaker points
        its expanders at their builder region."""
        from spinn_emu.protocol.structs import VCPU_OFF_USER0
        rid = self.core.chip.mem.read_word(self.core.vcpu + VCPU_OFF_USER0 + 4)
        if rid >= len(self.region_table()):
            raise self._error(f"user1 = {rid} is not a region id")
        return rid, np.frombuffer(self.region_bytes(rid), dtype="<u4")

    def region_gap_words(self, rid):
        """Words from region ``rid`` to the next region above it (None if it is the last):
        the extent of a region the host reserved without writing (sPyNNaker's table
        then says 0 words)."""
        table = self.region_table()
        start = table[rid].pointer
        above = [d.pointer for d in table if d.used and d.pointer > start]
        return (min(above) - start) // 4 if above else None

    def write_provenance(self, rid, words):
        """Write provenance words into region ``rid`` (as far as it is long: its n_words,
        or for a region reserved without a size, as far as the next region)."""
        desc = self.region_table()[rid]
        if not desc.used:
            return
        limit = desc.n_words or self.region_gap_words(rid)
        n = min(len(words), limit) if limit else len(words)
        self.core.chip.mem.write(desc.pointer, np.asarray(words[:n], "<u4").tobytes())

    def initialise(self):
        pass

    def tick(self, t, out):
        pass

    def receive(self, t, keys, payloads, has_payload):
        pass

    def end_tick(self, t):
        pass

    def pause(self, t):
        """The run reached its end after tick ``t`` (flush recordings)."""

    def on_signal(self, sig):
        pass

    def on_sdp(self, msg):
        pass

    def stop(self):
        pass
