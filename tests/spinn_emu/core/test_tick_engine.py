"""The tick engine on a lone chip (no other worker): a kernel failing in its tick
goes to RTE with the reason in IOBUF, and the other cores tick on."""
import time

from spinn_emu.consts import CpuState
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
