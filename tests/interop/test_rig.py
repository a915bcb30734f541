"""rig 2.4.1, unmodified, against a freshly started emulated SpiNN-3.

Everything goes over UDP to ``EMULATOR_HOST`` (boot port 54321, SCP port
17893); nothing from ``spinn_emu`` is imported.  The module shares one
emulator and one ``MachineController``; the tests run in file order.

rig predates Python 3.11: ``conftest.py`` installs the ``inspect.getargspec``
and ``collections.Iterable`` shims when pytest loads it, i.e. before this
module imports rig.

rig boots the board with its own bundled SC&MP 3.1.0 image and
``spin3_boot_options`` (hw_ver 3, led0 0x00000502; rig
``machine_control/boot.py``); it does not check the version it then finds.
It relies on the SC&MP 3.x behaviours that 4.0.0 dropped: the region-filtered
flood-fill core select (FFCS) and the P2P ``CMD_SIG`` state count that
``count_cores_in_state`` sends (spec protocols.md §3.4.7, §3.4.9, §9.3).
"""
from __future__ import annotations

import random
import time

import pytest

from rig.machine_control import MachineController
from rig.machine_control.boot import spin3_boot_options
from rig.machine_control.consts import AppState
from rig.routing_table import Routes, RoutingTableEntry

pytestmark = [pytest.mark.interop, pytest.mark.board, pytest.mark.slow]

#: Loopback address of this module's emulator (see conftest ``emulator``).
EMULATOR_HOST = "127.0.0.3"

CHIPS = {(0, 0), (0, 1), (1, 0), (1, 1)}
CORES_PER_CHIP = 18
ROUTER_ENTRIES = 1023
SDRAM_BASE = 0x6000_0000
SDRAM_SIZE = 128 * 1024 * 1024

#: rig does one SCP request at a time (window 1), so keep transfers modest.
BLOCK = 64 * 1024

APP_SDRAM = 41
APP_ROUTES = 42
APP_LOAD = 43


@pytest.fixture(scope="module")
def mc(emulator, deadline):
    """A MachineController that has booted the board."""
    controller = MachineController(emulator)
    with deadline(60, "MachineController.boot"):
        sent_boot = controller.boot(**spin3_boot_options)
    controller.sent_boot = sent_boot
    try:
        yield controller
    finally:
        for conn in controller.connections.values():
            conn.close()


def _poll(fn, want, timeout: float, interval: float = 0.1):
    """Call ``fn()`` until it returns ``want`` or ``timeout`` passes; return
    the last value."""
    end = time.monotonic() + timeout
    while True:
        got = fn()
        if got == want or time.monotonic() > end:
            return got
        time.sleep(interval)


# ---------------------------------------------------------------------------
def test_boot_and_software_version(mc, deadline):
    """boot() found no SC&MP (one-try CMD_VER), sent the boot image, and
    polled CMD_VER until the position was not (255, 255)."""
    assert mc.sent_boot is True, (
        "rig did not boot the board: CMD_VER was answered before any boot "
        "packet (the emulator must ignore SCP while unbooted)")
    with deadline(10, "get_software_version"):
        ver = mc.get_software_version(255, 255, 0)
        ver00 = mc.get_software_version(0, 0, 0)
    assert ver.position == (0, 0), ver
    assert ver00.position == (0, 0), ver00
    assert "SpiNNaker" in ver.version_string, ver
    assert ver.version_string.startswith("SC&MP/"), ver
    assert ver.software_version[0] >= 3, ver
    assert ver.buffer_size == 256, ver
    assert ver.virt_cpu == 0, ver


def test_get_system_info(mc, deadline):
    with deadline(30, "get_system_info"):
        info = mc.get_system_info()
    assert (info.width, info.height) == (2, 2)
    assert set(info) == CHIPS
    assert list(info.ethernet_connected_chips()) == [((0, 0), EMULATOR_HOST)]
    for xy, chip in info.items():
        assert chip.num_cores == CORES_PER_CHIP, (xy, chip)
        assert len(chip.core_states) == CORES_PER_CHIP, (xy, chip)
        assert all(s is AppState.idle for s in chip.core_states[1:]), \
            (xy, chip.core_states)
        assert chip.largest_free_rtr_mc_block == ROUTER_ENTRIES, (xy, chip)
        assert chip.largest_free_sdram_block >= 100 * 1024 * 1024, (xy, chip)
        assert chip.local_ethernet_chip == (0, 0), (xy, chip)
        assert chip.working_links, (xy, chip)
        assert chip.ethernet_up is (xy == (0, 0)), (xy, chip)
    assert info[0, 0].ip_address == EMULATOR_HOST


def test_sdram_alloc_write_read(mc, deadline):
    """sdram_alloc (CMD_ALLOC op 0) on each chip, write random bytes, read
    them back; then ``clear=True`` (CMD_FILL) gives zeros."""
    rng = random.Random(0x51C)
    blocks = {}
    with deadline(120, "sdram_alloc + write/read"):
        for x, y in sorted(CHIPS):
            addr = mc.sdram_alloc(BLOCK, tag=1, x=x, y=y, app_id=APP_SDRAM)
            assert SDRAM_BASE <= addr and \
                addr + BLOCK <= SDRAM_BASE + SDRAM_SIZE, (x, y, hex(addr))
            data = rng.randbytes(BLOCK)
            mc.write(addr, data, x, y)
            blocks[x, y] = addr, data
        for (x, y), (addr, data) in blocks.items():
            got = mc.read(addr, BLOCK, x, y)
            assert got == data, f"chip ({x}, {y}) at {addr:#x}"

        cleared = mc.sdram_alloc(BLOCK, x=1, y=1, app_id=APP_SDRAM,
                                 clear=True)
        assert cleared not in {a for a, _ in blocks.values()}
        assert mc.read(cleared, BLOCK, 1, 1) == bytes(BLOCK)


def test_iptags(mc, deadline):
    """iptag_set / iptag_get / iptag_clear on (0, 0)."""
    with deadline(10, "iptags"):
        mc.iptag_set(3, "127.0.0.1", 54_003, x=0, y=0)
        tag = mc.iptag_get(3, x=0, y=0)
        assert tag.addr == "127.0.0.1", tag
        assert tag.port == 54_003, tag
        assert tag.flags & 0x8000, f"tag not valid: {tag}"
        mc.iptag_clear(3, x=0, y=0)
        tag = mc.iptag_get(3, x=0, y=0)
        assert not tag.flags & 0x8000, f"tag still valid: {tag}"


ENTRIES = [
    RoutingTableEntry({Routes.east, Routes.core(1)}, 0x0001_0000,
                      0xFFFF_0000),
    RoutingTableEntry({Routes.north, Routes.south_west}, 0x0002_0000,
                      0xFFFF_0000),
    RoutingTableEntry({Routes.core(17)}, 0x0003_0100, 0xFFFF_FF00),
]


@pytest.mark.parametrize("xy", [(0, 0), (1, 1)],
                         ids=["chip00", "chip11"])
def test_routing_table_entries(mc, deadline, xy):
    """load_routing_table_entries (ALLOC_RTR, WRITE sv.sdram_sys, RTR load)
    and get_routing_table_entries (READ sv.rtr_copy, 1024 x 16 bytes)."""
    x, y = xy
    want = {(e.route, e.key, e.mask) for e in ENTRIES}
    with deadline(60, "routing table entries"):
        assert all(e is None for e in mc.get_routing_table_entries(x, y))
        mc.load_routing_table_entries(ENTRIES, x=x, y=y, app_id=APP_ROUTES)
        table = mc.get_routing_table_entries(x, y)
        assert len(table) == 1024
        used = [e for e in table if e is not None]
        assert {(rte.route, rte.key, rte.mask)
                for rte, _, _ in used} == want
        assert len(used) == len(ENTRIES)
        # app id from the copy's "free" field, which SARK's rtr_mc_set sets
        # to 0x8000 | app id for every loaded entry (rig
        # unpack_routing_table_entry; ST sark_hw.c).
        app_ids = sorted((hex(rte.key), app_id) for rte, app_id, _ in used)
        assert app_ids == sorted((hex(e.key), APP_ROUTES) for e in ENTRIES)

        mc.clear_routing_table_entries(x=x, y=y, app_id=APP_ROUTES)
        assert all(e is None for e in mc.get_routing_table_entries(x, y))


def test_load_application_lifecycle(mc, idle_image, deadline):
    """load_application (NN flood fill FFS/FFCS/FFD/FFE, legacy CMD_SIG
    count of WAIT, then START), sync0 -> run, stop -> idle."""
    targets = {xy: set(range(1, CORES_PER_CHIP)) for xy in CHIPS}
    n_cores = sum(len(cores) for cores in targets.values())
    with deadline(120, "load_application"):
        mc.load_application({str(idle_image): targets}, app_id=APP_LOAD)

    with deadline(30, "sync0 barrier"):
        n_sync0 = _poll(lambda: mc.count_cores_in_state("sync0", APP_LOAD),
                        n_cores, timeout=10)
    assert n_sync0 == n_cores

    with deadline(30, "sync0 -> run"):
        mc.send_signal("sync0", app_id=APP_LOAD)
        n_run = _poll(lambda: mc.count_cores_in_state("run", APP_LOAD),
                      n_cores, timeout=10)
    assert n_run == n_cores
    with deadline(30, "read cpu_state"):
        for (x, y), cores in sorted(targets.items()):
            for p in sorted(cores):
                state = mc.read_vcpu_struct_field("cpu_state", x, y, p)
                assert AppState(state) is AppState.run, (x, y, p, state)

    with deadline(30, "stop -> idle"):
        mc.send_signal("stop", app_id=APP_LOAD)

        def idle_chips():
            return {xy for xy in CHIPS
                    if all(s is AppState.idle for s in
                           mc.get_chip_info(*xy).core_states[1:])}
        idle = _poll(idle_chips, CHIPS, timeout=10, interval=0.2)
    assert idle == CHIPS, {
        xy: mc.get_chip_info(*xy).core_states for xy in CHIPS - idle}
    assert mc.count_cores_in_state("run", APP_LOAD) == 0


def test_discover_connections(mc, deadline):
    """discover_connections reads the P2P table and CMD_INFO of (0, 0) and
    opens a second connection to its IP address."""
    with deadline(30, "discover_connections"):
        assert mc.discover_connections() == 1
        assert (0, 0) in mc.connections
        assert mc.get_software_version(0, 0, 0).position == (0, 0)
