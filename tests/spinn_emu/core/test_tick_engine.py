"""The tick engine on a lone chip (no other worker): a kernel failing in its tick
goes to RTE with the reason in IOBUF, and the other cores tick on."""
import time

from spinn_emu.consts import CpuState, Signal
from spinn_emu.core.tick_kernel import TickKernel


class Steady(TickKernel):
    name = "steady"

    def __init__(self, core):
        super().__init__(core)
        self.fast = True
        self.ticks = []

    def tick(self, t, out):
        self.ticks.append(t)


class Boom(Steady):
    name = "boom"

    def tick(self, t, out):
        super().tick(t, out)
        if t == 3:
            raise RuntimeError("boom at 3")


def _run(chip, core_kernels):
    for p, k in core_kernels.items():
        core = chip.cores[p]
        core.kernel = k(core)
        core.time_base = 0
        core.state = CpuState.CPU_STATE_RUN
    chip.engine.kick(time.monotonic())
    end = time.monotonic() + 5
    while chip.engine.tick < 20 and time.monotonic() < end:
        chip.run_due()
    return [chip.cores[p] for p in core_kernels]


def test_a_kernel_failing_in_its_tick_is_rte_and_the_others_go_on(chip):
    bad, good = _run(chip, {1: Boom, 2: Steady})
    assert chip.engine.tick >= 20, chip.engine.tick
    assert bad.state == CpuState.CPU_STATE_RTE and bad.kernel is None
    assert good.state == CpuState.CPU_STATE_RUN and good.kernel.ticks[:20] == list(range(20))
    iobuf = chip.mem.read(bad.iobuf + 16, chip.mem.read_word(bad.iobuf + 12)).decode()
    assert "boom failed: tick 3: RuntimeError('boom at 3')" in iobuf


def _lif_core_in_sync0(chip):
    """A lif core loaded from test_batch's regions, in SYNC0 with its batch prepared."""
    from spinn_emu.core.aplx import kernel_class
    from tests.spinn_emu.core.test_batch import _neuron_regions
    from spinn_emu.protocol import regions as L
    core = chip.cores[2]
    regions = _neuron_regions()
    base = chip.sdram_heap.alloc(L.layout_regions(0, regions).total_size + 16, 30)
    lay = L.layout_regions(base, regions)
    for addr, data in lay.writes:
        chip.mem.write(addr, data)
    chip.mem.write_word(core.vcpu + 112, base)
    core.kernel = kernel_class("lif")(core)
    core.state = CpuState.CPU_STATE_INIT
    core._initialise(core.kernel)
    assert core.state == CpuState.CPU_STATE_SYNC0, chip.mem.read(core.iobuf + 16, 400)
    eng = chip.engine
    end = time.monotonic() + 2
    while eng._prepared is None and time.monotonic() < end:
        chip.run_due()
    assert eng._prepared is not None, "no batch was prepared in SYNC0"
    return core, eng


def _run_to_pause(chip, core, eng, check=None):
    """Release the core (SYNC0) and turn the chip's loop until it pauses (at most 5 s);
    ``check()`` after each turn."""
    core.signal(Signal.SIG_SYNC0)
    eng.kick(time.monotonic())
    end = time.monotonic() + 5
    while core.state != CpuState.CPU_STATE_PAUSE and time.monotonic() < end:
        chip.run_due()
        if check is not None:
            check()


def test_a_run_uses_the_batch_made_while_its_cores_waited_in_sync0(chip):
    """The batch of a load's cores is made in SYNC0, not in the run's first tick (where
    it made a real-time run start tens of ms late), and kept for their next run."""
    core, eng = _lif_core_in_sync0(chip)
    made = eng._prepared[1]
    assert made.cores == [core]
    core.pending_run_ticks = 10
    seen = []
    _run_to_pause(chip, core, eng, lambda: seen.append(eng._plan.batch if eng._plan else made))
    assert seen and all(b is made for b in seen)
    assert core.state == CpuState.CPU_STATE_PAUSE and core.kernel.ticks_run == 10
    assert eng._prepared[1] is made             # kept for the next run of the same core
    core.kernel = None                          # a stop or reload lets it go
    assert eng._prepared is None


def test_a_lone_workers_paced_ticks_are_one_compiled_call_each(chip):
    """Paced, every running core in the batch, no other worker: each tick is one
    batch_run call but the run's last (it ends the run the usual way); both ways
    count the overruns (here every tick: a period of 1 us)."""
    core, eng = _lif_core_in_sync0(chip)
    core.kernel.fast = False
    core.kernel.timer_period_us = 1
    batch = eng._prepared[1]
    calls = []
    run = batch.run
    batch.run = lambda *a, **kw: (calls.append((a[0], a[1], kw.get("paced"))), run(*a, **kw))[1]
    core.pending_run_ticks = 10
    _run_to_pause(chip, core, eng)
    assert core.state == CpuState.CPU_STATE_PAUSE and core.kernel.ticks_run == 10
    assert calls == [(t, 1, True) for t in range(eng.tick0, eng.tick0 + 9)]
    assert core.overruns == 10 and eng.overruns == 10
