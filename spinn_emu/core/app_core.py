"""An application core as SARK presents it: cpu_state, app_id, IOBUF, signals.

State machine (protocols §7.4, §3.4.10, §8.1 item 6):
IDLE --load--> INIT --(wait flag)--> WAIT --START--> kernel init --> SYNC0
                   \\--(no wait)------------------> kernel init --> SYNC0
SYNC0 --SYNC0 signal--> RUN; RUN --PAUSE--> PAUSE --CONT--> RUN;
STOP (any state) --> IDLE; EXIT --> EXIT; bad image --> RTE (reason in IOBUF).

An emulated FEC 7.4.1 binary (docs/spynnaker.md) differs: after start-up it is PAUSED
until CMD_RUNTIME (then SYNC0), a run ends in READY, and CMD_RUNTIME's arg3 sets its
time; a system binary goes to RUN at START and stays there; an expander runs to
completion at START (EXIT, i.e. FINISHED).
"""
import logging

from spinn_emu import consts as C
from spinn_emu.core.aplx import (APLX_SEARCH_BYTES, IMAGE_SIZE, ImageError, identify_image,
                                 kernel_class)
from spinn_emu.memory import MemoryFault
from spinn_emu.protocol.simulation import (CMD_CLEAR_IOBUF, CMD_PAUSE, CMD_PROVENANCE_EXIT,
                                           CMD_RUNTIME, CMD_STOP, SIMULATION_CONTROL_PORT,
                                           runtime_ticks)
from spinn_emu.protocol.structs import (IOBUF_OFF_USED, VCPU_OFF_APP_NAME, VCPU_OFF_IOBUF,
                                        VCPU_OFF_RT_CODE, VCPU_OFF_SW_VER, IobufHeader)

S = C.CpuState
RTE_SWERR = 13
KERNEL_LOAD_GRACE = 300.0   # s a kernel's start-up may hold the chip's loop (heartbeat)
log = logging.getLogger("spinn_emu.core")


class KernelError(Exception):
    """A kernel refused its configuration; the core goes to RTE."""


class AppCore:
    def __init__(self, chip, p):
        self.chip = chip
        self.p = p
        self.vcpu = C.VCPU_BASE + C.VCPU_SIZE * p
        self.kernel = None
        self.binary = None              # the real APLX (sPyNNaker/FEC) it emulates, if any
        self.initialised = False        # the kernel's start-up ran (READY is then a run's end)
        self.iobuf = 0
        self._end_tick = None           # first tick this core will not run (None: no end)
        self.pending_run_ticks = None   # set by SDP port 3 CMD_RUNTIME
        self.pending_start_time = None  # FEC: the time the next run starts at (CMD_RUNTIME arg3)
        self.next_sync = S.CPU_STATE_SYNC0
        self.overruns = 0
        self.time_base = None           # board tick of this core's local tick 0
        chip.mem.write(self.vcpu + 45, bytes([p]))           # phys_cpu
        self.write_vcpu(VCPU_OFF_SW_VER, C.SLLT_VER_NUM)
        chip.set_cpu_state(p, S.CPU_STATE_IDLE)

    @property
    def kernel(self):
        return self._kernel

    @kernel.setter
    def kernel(self, k):
        """The loaded kernel; the chip's 1 kHz timer serves only free-running ones. A
        kernel replaced or dropped (stop, reload, RTE) releases what it holds."""
        old = getattr(self, "_kernel", None)
        if old is not None and old is not k:
            self.chip.engine.forget(old)
            if hasattr(old, "release"):
                try:
                    old.release()
                except Exception:
                    log.exception("kernel release failed")
        self._kernel = k
        self.chip.worker.cores_changed += 1
        free = self.chip.free_running
        if k is not None and not getattr(k, "lockstep", False):
            free.add(self)
        else:
            free.discard(self)

    @property
    def end_tick(self):
        """The first board tick this core will not run (None: no end)."""
        return self._end_tick

    @end_tick.setter
    def end_tick(self, t):
        self._end_tick = t
        self.chip.worker.cores_changed += 1          # the engine's plan knows the ends

    @property
    def state(self):
        return self.chip.cpu_state(self.p)

    @state.setter
    def state(self, s):
        self.chip.set_cpu_state(self.p, s)

    @property
    def app_id(self):
        return self.chip.core_app_id(self.p)

    def write_vcpu(self, off, word):
        self.chip.mem.write_word(self.vcpu + off, word)

    # --- IOBUF (sark_io_buf) ------------------------------------------------------
    def log(self, text):
        mem = self.chip.mem
        if not self.iobuf:
            size = C.IOBUF_SIZE
            self.iobuf = self.chip.sys_heap.alloc(IobufHeader.sizeof() + size, 0)
            if not self.iobuf:
                return
            mem.write(self.iobuf, bytes(IobufHeader.sizeof()))
            self.write_vcpu(VCPU_OFF_IOBUF, self.iobuf)
        used = mem.read_word(self.iobuf + IOBUF_OFF_USED)
        data = text.encode("utf-8", "replace")[: max(0, C.IOBUF_SIZE - used)]
        if data:
            mem.write(self.iobuf + IobufHeader.sizeof() + used, data)
            mem.write_word(self.iobuf + IOBUF_OFF_USED, used + len(data))

    def clear_iobuf(self):
        if self.iobuf:
            self.chip.mem.write_word(self.iobuf + IOBUF_OFF_USED, 0)

    # --- loading (proc_start_app) ---------------------------------------------------
    def load(self, app_id, wait, image_addr):
        self.stop_kernel()
        self.clear_iobuf()
        self.chip.set_core_app_id(self.p, app_id)
        self.state = S.CPU_STATE_INIT
        try:
            image = identify_image(self._image_bytes(image_addr))
        except (ImageError, MemoryFault) as e:
            self._rte(f"load at 0x{image_addr:08x} refused: {e}")
            return
        name = image.binary or image.kernel
        self.chip.mem.write(self.vcpu + VCPU_OFF_APP_NAME, name.encode().ljust(16, b"\0")[:16])
        self.binary = image.binary
        self.initialised = False
        self.kernel = kernel_class(image.kernel)(self)
        if image.binary:
            self.log(f"SARK: app {app_id} binary {image.binary!r} emulated by kernel "
                     f"{image.kernel!r} on core {self.p}\n")
            log.info("chip %s core %d: binary %r emulated by kernel %r", self.chip.me, self.p,
                     image.binary, image.kernel)
        else:
            self.log(f"SARK: app {app_id} kernel {name!r} loaded on core {self.p}\n")
        if wait:
            self.state = S.CPU_STATE_WAIT
        else:
            self._start_kernel()

    def _image_bytes(self, addr):
        """The image at ``addr``: our descriptor, or as much of a real APLX as the
        build name may be in (less where the memory ends)."""
        mem = self.chip.mem
        head = mem.read(addr, IMAGE_SIZE)
        for size in (APLX_SEARCH_BYTES, APLX_SEARCH_BYTES // 4):
            try:
                return mem.read(addr, size)
            except MemoryFault:
                continue
        return head

    def _start_kernel(self):
        """The application's start-up (c_main) runs after SC&MP has answered
        the command that started it: the core shows INIT meanwhile."""
        self.state = S.CPU_STATE_INIT
        self.chip.call_later(0.0, self._initialise, self.kernel)

    def _initialise(self, kernel):
        if kernel is not self.kernel or self.state != S.CPU_STATE_INIT:
            return                                          # stopped or reloaded meanwhile
        self.initialised = True
        beat = getattr(self.chip, "beat", None)
        if beat is not None:
            beat(KERNEL_LOAD_GRACE)                         # numba may compile (cold cache)
        try:
            self.kernel.initialise()
        except KernelError as e:
            self._rte(f"{self.kernel.name}: {e}")
            return
        except Exception as e:                              # a bad region must not kill the chip
            self._rte(f"{self.kernel.name}: configuration rejected: {e!r}")
            return
        if getattr(self.kernel, "system_running", False):
            self.state = S.CPU_STATE_RUN        # a system binary serving requests
            return
        if getattr(self.kernel, "completes", False):
            # a system application (an expander) whose c_main returns: FINISHED
            self.state = S.CPU_STATE_EXIT
            return
        self.overruns = 0
        self.time_base = None
        if self.binary:
            # FEC simulation_run: spin1_start_paused, PAUSED until the host's CMD_RUNTIME
            # (the first run's length), then the SYNC0 barrier
            self.next_sync = S.CPU_STATE_SYNC0
            self.state = S.CPU_STATE_PAUSE
        else:
            self.next_sync = S.CPU_STATE_SYNC1
            self.state = S.CPU_STATE_SYNC0
        self.chip.engine.prepare_soon()

    @property
    def lockstep(self):
        return self.kernel is not None and getattr(self.kernel, "lockstep", False)

    def _begin_run(self):
        """SYNC0/SYNC1 released the core: it runs from the engine's next tick."""
        self.state = S.CPU_STATE_RUN
        start, self.pending_start_time = self.pending_start_time, None
        if self.binary and start is not None and self.lockstep:
            # FEC simulation.c: CMD_RUNTIME's arg3 is the core's time at the run's start
            # (a reset sends 0)
            self.time_base = self.chip.engine.next_tick - start
        started = getattr(self.kernel, "run_started", None)
        if started is not None:
            started()
        if self.lockstep:
            if self.time_base is None:          # the app's time starts at 0 (FEC simulation.c)
                self.time_base = self.chip.engine.next_tick
            ticks = self.pending_run_ticks
            if ticks is None:
                ticks = self.kernel.run_ticks
            self.pending_run_ticks = None
            self.end_tick = None if not ticks else self.chip.engine.next_tick + ticks

    def run_finished(self, t):
        """The tick engine ran this core's last tick of the run: pause (FEC
        simulation_handle_pause_resume); a new runtime then puts it in the
        next SYNC state."""
        # FEC 7.4.1's binaries end a run in READY (spinnman ExecutableType
        # USES_SIMULATION_INTERFACE end state); ours in PAUSE
        self.state = S.CPU_STATE_WAIT if self.binary else S.CPU_STATE_PAUSE
        self.end_tick = None
        k = self.kernel
        try:
            k.pause(t)
        except Exception as e:
            self.kernel_failed(f"pause: {e!r}", k)

    def kernel_failed(self, reason, kernel=None):
        """The running kernel raised: RTE with the reason in IOBUF. A failure of
        a kernel the core no longer runs (stopped or reloaded meanwhile) is only
        logged: it must not overwrite the state the stop left (IDLE)."""
        if kernel is not None and kernel is not self.kernel:
            log.info("chip %s core %d: a stopped kernel failed: %s", self.chip.me, self.p, reason)
            return
        self._rte(f"{getattr(self.kernel, 'name', 'kernel')} failed: {reason}")

    def _rte(self, reason):
        self.log(f"RTE: {reason}\n")
        log.info("chip %s core %d: %s", self.chip.me, self.p, reason)
        self.kernel = None
        self.chip.mem.write(self.vcpu + VCPU_OFF_RT_CODE, bytes([RTE_SWERR]))
        self.state = S.CPU_STATE_RTE

    def stop_kernel(self):
        if self.kernel is not None:
            try:
                self.kernel.stop()
            except Exception:
                log.exception("kernel stop failed")
        self.kernel = None

    # --- signals (scamp-app.c signal_app, SARK) ---------------------------------------
    def signal(self, sig):
        st = self.state
        if sig == C.Signal.SIG_STOP:
            self.stop_kernel()
            self.chip.set_core_app_id(self.p, 0)
            self.state = S.CPU_STATE_IDLE
        elif sig == C.Signal.SIG_INIT:
            self.stop_kernel()
            self.state = S.CPU_STATE_IDLE
        elif sig == C.Signal.SIG_PWRDN:
            self.stop_kernel()
            self.state = S.CPU_STATE_PWRDN
        elif sig == C.Signal.SIG_START:
            if st == S.CPU_STATE_WAIT and self.kernel is not None and not self.initialised:
                self._start_kernel()
        elif sig == C.Signal.SIG_SYNC0:
            if st == S.CPU_STATE_SYNC0:
                self._begin_run()
        elif sig == C.Signal.SIG_SYNC1:
            if st == S.CPU_STATE_SYNC1:
                self._begin_run()
        elif sig == C.Signal.SIG_PAUSE:
            if st == S.CPU_STATE_RUN:
                self.state = S.CPU_STATE_PAUSE
        elif sig == C.Signal.SIG_CONT:
            if st == S.CPU_STATE_PAUSE:
                self.state = S.CPU_STATE_RUN
        elif sig == C.Signal.SIG_EXIT:
            if self.kernel is not None:
                self.stop_kernel()
                self.state = S.CPU_STATE_EXIT
        elif self.kernel is not None:
            self.kernel.on_signal(sig)

    def timer_tick(self):
        """The chip's free-running 1 kHz timer, for kernels outside the lockstep."""
        if self.kernel is not None and not self.lockstep and self.state == S.CPU_STATE_RUN:
            self.kernel.tick()

    def on_sdp(self, msg):
        if self.kernel is None:
            return
        if self.lockstep and msg.dest_port == SIMULATION_CONTROL_PORT:
            self._simulation_control(msg)
        else:
            self.kernel.on_sdp(msg)

    def _simulation_control(self, msg):
        """FEC simulation.c simulation_control_scp_callback (SDP port 3)."""
        from spinn_emu.core.scamp.dispatch import Ctx, ok
        from spinn_emu.protocol.errors import ProtocolError
        from spinn_emu.protocol.scp import decode_request
        try:
            req = decode_request(msg.data)
        except ProtocolError:
            return
        cmd = req.cmd_rc
        if cmd == CMD_RUNTIME:
            self.pending_run_ticks = runtime_ticks(req.arg1, req.arg2, req.arg3)
            self.pending_start_time = req.arg3      # FEC: the run starts at this time
            if self.state == S.CPU_STATE_PAUSE or (self.binary and self.initialised
                                                    and self.state == S.CPU_STATE_WAIT):
                self.state = self.next_sync
                self.next_sync = (S.CPU_STATE_SYNC0 if self.next_sync == S.CPU_STATE_SYNC1
                                  else S.CPU_STATE_SYNC1)
        elif cmd in (CMD_STOP, CMD_PROVENANCE_EXIT):
            self.stop_kernel()
            self.state = S.CPU_STATE_EXIT
        elif cmd == CMD_CLEAR_IOBUF:
            self.clear_iobuf()
        elif cmd == CMD_PAUSE:
            self.end_tick = self.chip.engine.next_tick
        else:
            self.kernel.on_sdp(msg)
            return
        seq = req.seq
        Ctx(self.chip, msg, seq, self.p).finish(ok())
