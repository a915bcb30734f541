"""One chip's process: its memory, router, monitor (SC&MP) and application cores.

The loop is small: wait on the link inbox (and, on the Ethernet chip, the UDP
sockets) with a timeout set by the next timer; hand each arrival to its
handler; run the timers that are due. SCP handling lives in
``spinn_emu/core/scamp``; application cores in ``spinn_emu/core/app_core.py``.
"""
import heapq
import itertools
import logging
import os
import selectors
import signal
import time
from dataclasses import dataclass

from construct import GreedyBytes, Int8ul, Int32ul, Padding, Struct

from spinn_emu import consts as C
from spinn_emu.core.app_core import AppCore
from spinn_emu.fabric import Fabric, FrameKind, MAX_HOPS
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
    x: int
    y: int
    board_ns: str               # the board's link namespace (fabric.inbox_path)
    host: str = C.DEFAULT_HOST
    booted: bool = False
    pcap: str = None
    seed: int = 0
    ready_fd: int = -1          # pipe end the Ethernet chip writes its status line to
    heartbeat: object = None    # shared doubles, one per chip: this loop's last turn
    index: int = 0              # this chip's slot in ``heartbeat``


class Chip:
    def __init__(self, cfg):
        self.cfg = cfg
        self.x, self.y = cfg.x, cfg.y
        self.me = (cfg.x, cfg.y)
        self.p2p_addr = (cfg.x << 8) | cfg.y
        self.is_eth = self.me == C.ETH_CHIP
        self.links = C.SPINN3_LINKS[self.me]
        self.started = time.monotonic()
        self._timers = []
        self._tseq = itertools.count()
        self._ids = itertools.count(1)
        self.pending = {}
        self.flood_seen = set()
        self.running = True

        self.mem = Memory()
        self.mc = McTable()
        self.rtr = RouterRegisters()
        routes = p2p_routes(self.me, C.SPINN3_LINKS, lambda c, l: C.link_dest(c[0], c[1], l))
        self.p2p = build_p2p_table(routes)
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

        self.cores = [None] + [AppCore(self, p) for p in range(1, C.NUM_CPUS)]
        self.set_cpu_state(0, C.CpuState.CPU_STATE_RUN)
        self.mem.write(C.VCPU_BASE + 72, b"scamp-3".ljust(16, b"\0"))

        from spinn_emu.core.scamp.iptags import IpTagTable
        self.iptags = IpTagTable()
        self.leds = 0
        self.sync_beacon = False
        self.ff = None
        self.counting = False
        self.fabric = Fabric(cfg.board_ns, self.me, self.links)
        from spinn_emu.tick_engine import TickEngine
        self.engine = TickEngine(self)
        self.sel = selectors.DefaultSelector()
        self.sel.register(self.fabric.sock, selectors.EVENT_READ, self._on_fabric)
        self.eth = None
        if self.is_eth:
            from spinn_emu.core.scamp.eth import Ethernet
            self.eth = Ethernet(self, cfg.host, cfg.pcap)
        self.call_every(0.010, self._tick_sv_clock)
        self.call_every(0.001, self._tick_cores)

    # --- sv -------------------------------------------------------------------
    def _write_sv(self):
        now = int(time.time())
        ident = bytes(range(C.NUM_CPUS)) + b"\xff\xff"
        ip = bytes(int(o) for o in self.cfg.host.split(".")) if self.is_eth else b"\0\0\0\0"
        sv = dict(
            p2p_addr=self.p2p_addr, p2p_dims=(C.BOARD_WIDTH << 8) | C.BOARD_HEIGHT,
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
            rtr_free=self.mc.rtr_free, p2p_active=len(C.CHIPS), app_data=0, shm_buf=0,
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
        CLOCK_MONOTONIC time, shared by the chip processes, so that the whole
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

    def core_app_id(self, p):
        return self.mem.sysram[(C.VCPU_BASE & 0x7FFF) + C.VCPU_SIZE * p + VCPU_OFF_APP_ID]

    def set_core_app_id(self, p, app_id):
        self.mem.sysram[(C.VCPU_BASE & 0x7FFF) + C.VCPU_SIZE * p + VCPU_OFF_APP_ID] = app_id & 0xFF

    def count_cores(self, app_id, app_mask, state):
        """Application cores (1..17) with (app & mask) == app_id in ``state``."""
        return sum(1 for p in range(1, C.NUM_CPUS)
                   if (self.core_app_id(p) & app_mask) == app_id and self.cpu_state(p) == state)

    # --- timers -----------------------------------------------------------------
    def call_later(self, delay, fn, *args):
        h = [time.monotonic() + delay, next(self._tseq), fn, args, True]
        heapq.heappush(self._timers, h)
        return h

    @staticmethod
    def cancel(handle):
        if handle is not None:
            handle[4] = False

    def call_every(self, period, fn):
        def again():
            fn()
            self.call_later(period, again)
        self.call_later(period, again)

    def run_due(self):
        """Run the timers that are due now (what one turn of the loop does;
        unit tests drive a Chip with it)."""
        self._run_timers()

    def _run_timers(self):
        now = time.monotonic()
        while self._timers and self._timers[0][0] <= now:
            _, _, fn, args, live = heapq.heappop(self._timers)
            if live:
                try:
                    fn(*args)
                except Exception:                       # never lose the chip to one bug
                    log.exception("chip %s: timer %r failed", self.me, fn)

    def new_id(self):
        return next(self._ids) & 0xFFFFFFFF

    # --- application-core time base (1 kHz) ---------------------------------------
    def _tick_cores(self):
        for core in self.cores[1:]:
            core.timer_tick()

    # --- SDP routing (scamp-3.c proc_route_msg) ------------------------------------
    def route_sdp(self, msg):
        """Deliver or forward an SDP message that arrived here (from Ethernet,
        a link, or a local handler's reply)."""
        from spinn_emu.core.scamp.route_msg import proc_route_msg
        proc_route_msg(self, msg)

    def send_p2p(self, dest, kind, payload, hops=0):
        """Send a frame toward chip ``dest`` by the P2P table; False if unroutable."""
        code = p2p_lookup(self.p2p, dest[0], dest[1])
        if code == P2P_MONITOR:
            return False
        if code == P2P_NONE or hops >= MAX_HOPS:
            return False
        return self.fabric.send_link(code, kind, payload, dst=dest, hops=hops + 1)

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

    # --- fabric intake -------------------------------------------------------------------
    def _on_fabric(self, _sock):
        for _ in range(256):
            fr = self.fabric.recv()
            if fr is None:
                return
            try:
                self._on_frame(fr)
            except Exception:
                log.exception("chip %s: bad frame kind %s", self.me, fr.kind)

    def _on_frame(self, fr):
        kind = fr.kind
        if kind == FrameKind.NN:
            if self.booted or NnFlood.parse(fr.payload).op == NnOp.BOOT:
                self._nn_receive(bytes(fr.payload))
            return
        if not self.booted:
            return
        dest = (fr.dst_x, fr.dst_y)
        if kind in (FrameKind.SDP, FrameKind.COUNT, FrameKind.COUNT_REPLY) and dest != self.me:
            self.send_p2p(dest, kind, bytes(fr.payload), fr.hops)
            return
        if kind == FrameKind.MC:
            self.engine.on_batch(fr.link, bytes(fr.payload))
        elif kind == FrameKind.SDP:
            self.route_sdp(decode_sdp(bytes(fr.payload)))
        elif kind in (FrameKind.COUNT, FrameKind.COUNT_REPLY):
            from spinn_emu.core.scamp.cmd_app import p2p_count_frame
            p2p_count_frame(self, kind, (fr.src_x, fr.src_y), bytes(fr.payload))
        elif kind in (FrameKind.PEEK, FrameKind.PEEK_REPLY, FrameKind.POKE, FrameKind.POKE_REPLY):
            from spinn_emu.core.scamp.cmd_mem import link_frame
            link_frame(self, kind, fr.link, bytes(fr.payload))

    # --- main loop ---------------------------------------------------------------------
    def beat(self, grace=0.0):
        """Tell the supervisor this loop is alive (every turn), or that the work
        about to start may legitimately hold it for up to ``grace`` seconds
        (loading a kernel: numba may compile)."""
        hb = self.cfg.heartbeat
        if hb is not None:
            hb[self.cfg.index] = time.monotonic() + grace

    def run(self):
        parent = os.getppid()
        last_parent_check = 0.0
        while self.running:
            self.beat()
            timeout = 0.05
            if self.fabric.pending:
                self.fabric.flush()
                if self.fabric.pending:
                    timeout = 0.0005            # a neighbour's inbox is full: retry soon
            if self._timers:
                timeout = max(0.0, min(timeout, self._timers[0][0] - time.monotonic()))
            for key, _ in self.sel.select(timeout):
                try:
                    key.data(key.fileobj)
                except Exception:
                    log.exception("chip %s: handler failed", self.me)
            self._run_timers()
            now = time.monotonic()
            if now - last_parent_check > 0.5:
                last_parent_check = now
                if os.getppid() != parent:           # supervisor gone: no orphans
                    break
        self.close()

    def close(self):
        if self.eth is not None:
            self.eth.close()
        self.fabric.close()


def _set_process_name(name):
    """Name the process (``/proc/PID/comm``) so ``ps`` shows which chip it is."""
    try:
        import ctypes
        ctypes.CDLL(None).prctl(15, name.encode()[:15], 0, 0, 0)     # PR_SET_NAME
    except (OSError, AttributeError):
        pass


def _die_with_parent(parent):
    """SIGKILL this process when the supervisor dies (PR_SET_PDEATHSIG, done by the
    kernel: it works however stuck the chip is)."""
    try:
        import ctypes
        ctypes.CDLL(None).prctl(1, signal.SIGKILL, 0, 0, 0)        # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:      # it died before the prctl
        os._exit(0)


def run_chip(cfg, parent=None):
    """Entry point of a chip process."""
    _die_with_parent(parent if parent is not None else os.getppid())
    os.setpgid(0, 0)            # group signals (Ctrl-C, timeout) reach the supervisor only
    _set_process_name(f"spinn_emu {cfg.x},{cfg.y}")
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    chip = None

    def stop(_sig, _frm):
        if chip is not None:
            chip.running = False
        else:
            raise SystemExit(0)
    signal.signal(signal.SIGTERM, stop)
    logging.basicConfig(level=logging.DEBUG if os.environ.get("SPINN_EMU_DEBUG") else logging.INFO,
                        format="spinn_emu: %(message)s")
    try:
        chip = Chip(cfg)
    except OSError as e:
        if cfg.ready_fd >= 0:
            os.write(cfg.ready_fd, f"error {cfg.x} {cfg.y} {e}\n".encode())
        raise SystemExit(3)
    if cfg.ready_fd >= 0:
        os.write(cfg.ready_fd, f"ok {cfg.x} {cfg.y}\n".encode())
        os.close(cfg.ready_fd)
    prof_dir = os.environ.get("SPINN_EMU_PROFILE")     # developer aid: cProfile per chip
    if prof_dir:
        import cProfile
        prof = cProfile.Profile()
        prof.runcall(chip.run)
        prof.dump_stats(os.path.join(prof_dir, f"chip_{cfg.x}_{cfg.y}.prof"))
    else:
        chip.run()
