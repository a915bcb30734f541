"""Router registers at RTR_BASE (chip-and-kernels §2.6-§2.7; sark_hw.c rtr_init,
rtr_diag_init; spinnman clear_router_diagnostic_counters writes 0xFFFFFFFF
to 0xF100002C, protocols §8.1)."""
import pytest

from spinn_emu.memory import Memory
from spinn_emu.router.diagnostics import RouterRegisters

RTR, RTR_U = 0xE1000000, 0xF1000000
RTR_CONTROL, RTR_DGEN, RTR_FR, RTR_DGF0, RTR_DGC0 = 0x00, 0x2C, 0x84, 0x200, 0x300

# sark_hw.c dgf_init (spinnaker_tools 813bfef)
SARK_DGF_INIT = (
    0x01FE7CF1, 0x01FEBCF1, 0x01FE7CF2, 0x01FEBCF2,
    0x01FE7CF4, 0x01FEBCF4, 0x01FE7CF8, 0x01FEBCF8,
    0x0001FCF1, 0x0001FCF2, 0x0001FCF4, 0x0001FCF8,
    0, 0, 0, 0,
)


@pytest.fixture
def rr():
    r = RouterRegisters()
    mem = Memory()
    mem.map_device(RTR, r.regs, r.on_write)
    r.mem = mem
    return r


def counters(rr):
    return [rr.mem.read_word(RTR + RTR_DGC0 + 4 * i) for i in range(16)]


def test_boot_values(rr):
    assert rr.mem.read_word(RTR + RTR_CONTROL) == 0x00400001       # monitor 0
    assert RouterRegisters(monitor=3).regs[0] == 0x00400301
    assert rr.mem.read_word(RTR + RTR_DGEN) & 0xFFFF == 0xFFFF     # 16 counters enabled
    assert counters(rr) == [0] * 16
    assert rr.fixed_route == 0


def test_boot_filters_count_local_and_external_traffic(rr):
    got = [rr.mem.read_word(RTR + RTR_DGF0 + 4 * i) for i in range(8)]
    assert got == list(SARK_DGF_INIT[:8])


def test_boot_filters_match_sark(rr):
    got = [rr.mem.read_word(RTR + RTR_DGF0 + 4 * i) for i in range(16)]
    assert got == list(SARK_DGF_INIT)


def test_dgen_all_ones_resets_every_counter(rr):
    for i in range(16):
        rr.counters[i] = 1000 + i
    rr.mem.write_word(RTR_U + RTR_DGEN, 0xFFFFFFFF)                 # spinnman's clear
    assert counters(rr) == [0] * 16
    assert rr.mem.read_word(RTR + RTR_DGEN) == 0x0000FFFF          # reset bits self-clear


def test_dgen_resets_only_the_selected_counters(rr):
    for i in range(16):
        rr.counters[i] = 1 + i
    rr.mem.write_word(RTR + RTR_DGEN, (0b101 << 16) | 0xFFFF)
    assert counters(rr) == [0, 2, 0] + [4 + i for i in range(13)]
    rr.mem.write_word(RTR + RTR_DGEN, 0x0000FFFF)                  # no reset bits
    assert counters(rr)[1] == 2


def test_writes_elsewhere_do_not_reset(rr):
    rr.counters[0] = 5
    rr.mem.write_word(RTR + RTR_DGF0, 0x01FE7CF1)
    rr.mem.write(RTR + 0x28, b"\xFF" * 4)                          # the word before DGEN
    assert counters(rr)[0] == 5


def test_fixed_route_register(rr):
    rr.fixed_route = (1 << 6 + 5) | 1
    assert rr.mem.read_word(RTR_U + RTR_FR) == (1 << 11) | 1
