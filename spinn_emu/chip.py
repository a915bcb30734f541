"""One chip: its memory, router, P2P table, monitor (SC&MP) and application cores.

A chip is state plus handlers; the worker process that hosts it
(``spinn_emu/worker.py``) runs the loop, the timers and the links. SCP
handling lives in ``spinn_emu/core/scamp``; application cores in
``spinn_emu/core/app_core.py``; the tick engine is the worker's.
"""
import itertools
import logging
import time
from dataclasses import dataclass

from construct import GreedyBytes, Int8ul, Int32ul, Padding, Struct

from spinn_emu import consts as C
from spinn_emu.core.app_core import AppCore
from spinn_emu.fabric import MAX_HOPS, ChipPort, FrameKind
from spinn_emu.machine import Machine
from spinn_emu.memory import Memory, SarkHeap
from spinn_emu.protocol.sdp import decode_sdp, encode_sdp
from spinn_emu.protocol.structs import SV_OFF, Sv, VCPU_OFF_APP_ID, VCPU_OFF_CPU_STATE
from spinn_emu.router.diagnostics import RouterRegisters
from spinn_emu.router.p2p import P2P_MONITOR, P2P_NONE, build_p2p_table, p2p_lookup, p2p_routes
from spinn_emu.router.table import McTable

log = logging.getLogger("spinn_emu.chip")

# NN flood payload (our fabric's form of SC&MP's NN packets).
NnFlood = Struct(
    "flood_id" / Int32ul,
    "op" / Int8ul,
    Padding(3),
    "key" / Int32ul,
    "data" / Int32ul,
    "extra" / GreedyBytes,
)


class NnOp:
    SIGNAL = 1      # data = signal word (signal << 16 | app_mask << 8 | app_id)
    FFS = 2         # key = pid
    FFCS = 3        # key = core mask, data = region word
    FFD = 4         # key = address, extra = block
    FFE = 5         # key = pid, data = app_id << 24 | flags << 18
    BOOT = 6        # extra = f64 ready time (CLOCK_MONOTONIC) + the 128 boot bytes of sv


@dataclass
class ChipConfig:
    """A lone chip of a SpiNN-3, hosted by a worker of its own (unit tests): its
    neighbours are absent, so its links are down."""
    x: int
    y: int
    board_ns: str               # the link namespace (fabric.inbox_path)
    booted: bool = False
    seed: int = 0


def lone_chip(cfg: ChipConfig) -> "Chip":
    from spinn_emu.worker import Worker, WorkerConfig
    m = Machine.spinn3()
    placement = {c: (0 if c == (cfg.x, cfg.y) else 1) for c in m.chips}
    w = Worker(WorkerConfig(m, cfg.board_ns, 0, placement, booted=cfg.booted, seed=cfg.seed))
    w.transport.dead.add(1)             # the other chips' worker never exists
    chip = w.chips[m.index((cfg.x, cfg.y))]
    chip.close = w.close                # closing the chip closes its worker
    return chip


class Chip:
    """One chip's state: memory, router, P2P table, SC&MP and application cores.
    It acts through its worker (``self.worker``: call later, deliver a frame to a
    neighbour, register a socket); it owns no process and no loop."""

    def __init__(self, me, worker):
        cfg = worker.cfg
        m = worker.machine
        self.worker = worker
        self.cfg = cfg
        self.machine = m
        self.x, self.y = me
        self.me = me
        self.index = m.index(me)
        self.p2p_addr = (self.x << 8) | self.y
        self.is_eth = me == m.eth_chip
        self.links = m.links[me]
        self.started = time.monotonic()
        self._ids = itertools.count(1)
        self.pending = {}
        self.flood_seen = set()

        self.mem = Memory()
        self.mc = McTable()
        self.rtr = RouterRegisters(regs=worker.router_regs[worker.chip_slot[self.index]])
        self.p2p = build_p2p_table(p2p_routes(me, m.links, m.neighbour))
        self.mem.map_device(C.RTR_BASE_BUF, self.rtr.regs, self.rtr.on_write)
        self.mem.map_device(C.RTR_BASE_BUF + 0x4000, self.mc.route, self.mc.touched)
        self.mem.map_device(C.RTR_BASE_BUF + 0x8000, self.mc.key, self.mc.touched)
        self.mem.map_device(C.RTR_BASE_BUF + 0xC000, self.mc.mask, self.mc.touched)
        self.mem.map_device(C.RTR_BASE_BUF + C.RTR_P2P_OFFSET, self.p2p)

        self.sys_heap = SarkHeap(self.mem, C.SYS_HEAP_BASE, C.SDRAM_TOP)
        self.rtr_copy = self.sys_heap.alloc(len(self.mc.copy) * 16, 0)
        self.mem.map_device(self.rtr_copy, self.mc.copy)
        self.alloc_tag = self.sys_heap.alloc(65536 * 4, 0)
        self.sdram_heap = SarkHeap(self.mem, C.SDRAM_BASE_USER, C.SDRAM_SYS, self.alloc_tag)
        self.sysram_heap = SarkHeap(self.mem, C.SYSRAM_HEAP_BASE, C.SYSRAM_HEAP_TOP)
        self.booted = cfg.booted
        self.ready_at = 0.0 if cfg.booted else None
        self._write_sv()

        self.free_running = set()      # cores whose kernel runs off the 1 kHz timer
        self.cores = [None] + [AppCore(self, p) for p in range(1, C.NUM_CPUS)]
        self.set_cpu_state(0, C.CpuState.CPU_STATE_RUN)
        self.mem.write(C.VCPU_BASE + 72, b"scamp-3".ljust(16, b"\0"))

        from spinn_emu.core.scamp.iptags import IpTagTable
        self.iptags = IpTagTable()
        self.leds = 0
        self.sync_beacon = False
        self.ff = None
        self.counting = False
        self.fabric = ChipPort(worker, me)
        self.sel = worker.sel
        self.eth = None
        if self.is_eth:
            from spinn_emu.core.scamp.eth import Ethernet
            self.eth = Ethernet(self, cfg.host, cfg.pcap)
        self.call_every(0.010, self._tick_sv_clock)
        self.call_every(0.001, self._tick_cores)

    @property
    def engine(self):
        return self.worker.engine

    # --- sv -------------------------------------------------------------------
    def _write_sv(self):
        now = int(time.time())
        ident = bytes(range(C.NUM_CPUS)) + b"\xff\xff"
        ip = bytes(int(o) for o in self.cfg.host.split(".")) if self.is_eth else b"\0\0\0\0"
        sv = dict(
            p2p_addr=self.p2p_addr, p2p_dims=(self.machine.width << 8) | self.machine.height,
            dbg_addr=0, p2p_up=1, last_id=0, eth_addr=0, hw_ver=3, eth_up=int(self.is_eth),
            p2pb_repeats=4, p2p_sql=4, clk_div=0x33, tp_scale=0, clock_ms=0, time_ms=0,
            ltpc_period=0, unix_time=now, tp_timer=0, cpu_clk=200, mem_clk=130, forward=0x3F,
            retry=0, peek_time=200, led_period=1, netinit_bc_wait=50, netinit_phase=0xFF,
            p2p_root=0, led0=C.BOOT_LED0_SPINN3, led1=0, clock_drift=0,
            random=self.cfg.seed & 0xFFFFFFFF, root_chip=int(self.is_eth), num_buf=7,
            boot_delay=20, soft_wdog=0, sync_alignment=0, sysram_heap=C.SYSRAM_HEAP_BASE,
            sdram_heap=C.SDRAM_BASE_USER, iobuf_size=C.IOBUF_SIZE, sdram_bufs=C.SDRAM_BUFS,
            sysbuf_size=32768, boot_sig=now, mem_ptr=0, lock=0, link_en=0x3F, last_biff_id=0,
            bt_flags=0, shm_root=bytes(8), utmp=[0, 0, 0, 0], status_map=bytes(20),
            p2v_map=ident, v2p_map=ident, num_cpus=C.NUM_CPUS, rom_cpus=0, board_addr=0,
            sdram_base=C.SDRAM_BASE_USER, sysram_base=C.SYSRAM_USER_BASE,
            sdram_sys=C.SDRAM_SYS, vcpu_base=C.VCPU_BASE, sys_heap=C.SYS_HEAP_BASE,
            rtr_copy=self.rtr_copy, hop_table=0, alloc_tag=self.alloc_tag,
            rtr_free=self.mc.rtr_free, p2p_active=self.machine.n_chips, app_data=0, shm_buf=0,
            mbox_flags=0, ip_addr=ip, fr_copy=0, board_info=0, sw_ver=C.SLLT_VER_NUM,
        )
        self.mem.write(C.SV_BASE, Sv.build(sv))

    def apply_boot_sv(self, boot_bytes):
        """Take the board-specific values the host put in the boot image (§4.2):
        hw_ver, unix_time and led0 of its first 128 sv bytes."""
        if len(boot_bytes) < 128:
            return
        sent = Sv.parse(bytes(boot_bytes[:128]) + bytes(Sv.sizeof() - 128))
        sv = Sv.parse(self.mem.read(C.SV_BASE, Sv.sizeof()))
        sv.hw_ver, sv.unix_time, sv.led0 = sent.hw_ver, sent.unix_time, sent.led0
        self.mem.write(C.SV_BASE, Sv.build(sv))

    def _tick_sv_clock(self):
        ms = int((time.monotonic() - self.started) * 1000)
        self.mem.write(C.SV_BASE + SV_OFF["clock_ms"], ms.to_bytes(8, "little"))
        self.mem.write(C.SV_BASE + SV_OFF["time_ms"], (ms % 1000).to_bytes(2, "little"))
        self.mem.write(C.SV_BASE + SV_OFF["rtr_free"], self.mc.rtr_free.to_bytes(2, "little"))

    @property
    def ready(self):
        return self.booted and self.ready_at is not None and time.monotonic() >= self.ready_at

    def boot_now(self, boot_bytes=b"", ready_at=None):
        """Booted now; VER reports real coordinates from ``ready_at`` (a
        CLOCK_MONOTONIC time, shared by the worker processes, so that the whole
        board becomes ready at the same moment)."""
        if self.booted:
            return
        self.booted = True
        self.ready_at = time.monotonic() if ready_at is None else ready_at
        if boot_bytes:
            self.apply_boot_sv(boot_bytes)

    # --- vcpu -------------------------------------------------------------------
    def cpu_state(self, p):
        return self.mem.sysram[(C.VCPU_BASE & 0x7FFF) + C.VCPU_SIZE * p + VCPU_OFF_CPU_STATE]

    def set_cpu_state(self, p, state):
        self.mem.sysram[(C.VCPU_BASE & 0x7FFF) + C.VCPU_SIZE * p + VCPU_OFF_CPU_STATE] = int(state)
        self.worker.cores_changed += 1

    def core_app_id(self, p):
        return self.mem.sysram[(C.VCPU_BASE & 0x7FFF) + C.VCPU_SIZE * p + VCPU_OFF_APP_ID]

    def set_core_app_id(self, p, app_id):
        self.mem.sysram[(C.VCPU_BASE & 0x7FFF) + C.VCPU_SIZE * p + VCPU_OFF_APP_ID] = app_id & 0xFF

    def count_cores(self, app_id, app_mask, state):
        """Application cores (1..17) with (app & mask) == app_id in ``state``."""
        vcpu, size, sr = C.VCPU_BASE & 0x7FFF, C.VCPU_SIZE, self.mem.sysram
        apps = sr[vcpu + size + VCPU_OFF_APP_ID:vcpu + size * C.NUM_CPUS + VCPU_OFF_APP_ID:size]
        states = sr[vcpu + size + VCPU_OFF_CPU_STATE:
                    vcpu + size * C.NUM_CPUS + VCPU_OFF_CPU_STATE:size]
        if state not in states:                 # (a host polling for a state not yet here)
            return 0
        return sum(1 for a, s in zip(apps, states) if s == state and (a & app_mask) == app_id)

    # --- timers (the worker's) ------------------------------------------------------
    def call_later(self, delay, fn, *args):
        return self.worker.call_later(delay, fn, *args)

    def cancel(self, handle):
        self.worker.cancel(handle)

    def call_every(self, period, fn):
        def again():
            fn()
            self.call_later(period, again)
        self.call_later(period, again)

    def run_due(self):
        """Run what is due now (one turn of the worker's loop; unit tests use it)."""
        self.worker.run_due()

    def beat(self, grace=0.0):
        self.worker.beat(grace)

    def new_id(self):
        return next(self._ids) & 0xFFFFFFFF

    # --- application-core time base (1 kHz) ---------------------------------------
    def _tick_cores(self):
        if self.free_running:
            for core in sorted(self.free_running, key=lambda c: c.p):
                core.timer_tick()

    # --- SDP routing (scamp-3.c proc_route_msg) ------------------------------------
    def route_sdp(self, msg):
        """Deliver or forward an SDP message that arrived here (from Ethernet,
        a link, or a local handler's reply)."""
        from spinn_emu.core.scamp.route_msg import proc_route_msg
        proc_route_msg(self, msg)

    def route_sdp_many(self, msg, datas):
        """:meth:`route_sdp` of ``msg`` with each of ``datas`` as its data."""
        from spinn_emu.core.scamp.route_msg import proc_route_msgs
        proc_route_msgs(self, msg, datas)

    def route_sdp_packed(self, msg, raw, ends, n):
        """:meth:`route_sdp_many` of the packets ``raw[ends[i - 1]:ends[i]]``, i < n."""
        from spinn_emu.core.scamp.route_msg import proc_route_packed
        proc_route_packed(self, msg, raw, ends, n)

    def send_p2p(self, dest, kind, payload, hops=0, src=None):
        """Send a frame toward chip ``dest`` by the P2P table (``src``: the chip it
        came from, when forwarding one); False if unroutable."""
        code = p2p_lookup(self.p2p, dest[0], dest[1])
        if code == P2P_MONITOR:
            return False
        if code == P2P_NONE or hops >= MAX_HOPS:
            return False
        return self.fabric.send_link(code, kind, payload, dst=dest, src=src, hops=hops + 1)

    def forward_sdp(self, msg, hops=0):
        return self.send_p2p((msg.dest_x, msg.dest_y), FrameKind.SDP, encode_sdp(msg), hops)

    # --- NN floods ------------------------------------------------------------------
    def flood(self, op, key=0, data=0, extra=b""):
        """Start an NN flood: act on it here, then tell every neighbour."""
        fid = ((self.p2p_addr << 16) | (self.new_id() & 0xFFFF))
        payload = NnFlood.build(dict(flood_id=fid, op=op, key=key, data=data, extra=extra))
        self._nn_receive(payload, origin=True)

    def _nn_receive(self, payload, origin=False):
        nn = NnFlood.parse(payload)
        if nn.flood_id in self.flood_seen:
            return
        self.flood_seen.add(nn.flood_id)
        if len(self.flood_seen) > 4096:
            self.flood_seen = set(list(self.flood_seen)[-1024:])
        for l in self.links:
            self.fabric.send_link(l, FrameKind.NN, payload)
        from spinn_emu.core.scamp.cmd_nn import nn_rcv
        nn_rcv(self, nn)

    # --- frames from the links ----------------------------------------------------------
    def on_frame(self, fr):
        kind = fr.kind
        if kind == FrameKind.NN:
            if self.booted or NnFlood.parse(fr.payload).op == NnOp.BOOT:
                self._nn_receive(bytes(fr.payload))
            return
        if not self.booted:
            return
        dest = (fr.dst_x, fr.dst_y)
        if kind in (FrameKind.SDP, FrameKind.COUNT, FrameKind.COUNT_REPLY) and dest != self.me:
            self.send_p2p(dest, kind, bytes(fr.payload), fr.hops, (fr.src_x, fr.src_y))
            return
        if kind == FrameKind.SDP:
            self.route_sdp(decode_sdp(bytes(fr.payload)))
        elif kind in (FrameKind.COUNT, FrameKind.COUNT_REPLY):
            from spinn_emu.core.scamp.cmd_app import p2p_count_frame
            p2p_count_frame(self, kind, (fr.src_x, fr.src_y), bytes(fr.payload))
        elif kind in (FrameKind.PEEK, FrameKind.PEEK_REPLY, FrameKind.POKE, FrameKind.POKE_REPLY):
            from spinn_emu.core.scamp.cmd_mem import link_frame
            link_frame(self, kind, fr.link, bytes(fr.payload))

    def close(self):
        if self.eth is not None:
            self.eth.close()
            self.eth = None
