"""spinnman 1!7.4.1, unmodified, against a freshly started emulated SpiNN-3.

Everything goes over UDP to ``EMULATOR_HOST`` (boot port 54321, SCP port
17893); nothing from ``spinn_emu`` is imported.  The module shares one
emulator and one transceiver; the tests run in file order and build on each
other only through the board's state (the transceiver boots it once).

spinnman refuses ``127.0.0.1`` for a SpiNN-3 (``transceiver_factory.py``
treats it as a virtual board and raises ``NotImplementedError``), so the
board lives on ``127.0.0.2``.  The configuration (``[Machine] version = 3``)
comes from the ``spinnman_writer`` fixture in ``conftest.py``.
"""
from __future__ import annotations

import logging
import random
import time
from types import SimpleNamespace
from typing import Iterable, List

import pytest

from spinn_machine import CoreSubset, CoreSubsets, MulticastRoutingEntry, RoutingEntry
from spinn_machine.tags import IPTag
from spinnman.messages.scp.enums import Signal
from spinnman.model.enums import CPUState
from spinnman.transceiver import create_transceiver_from_hostname

pytestmark = [pytest.mark.interop, pytest.mark.board, pytest.mark.slow]

#: Loopback address of this module's emulator (see conftest ``emulator``).
EMULATOR_HOST = "127.0.0.2"

#: SpiNN-3 facts that ``get_machine_details`` must report (SpiNNMachine
#: ``version_3.py`` / ``version_spin1.py``; spec protocols.md §8.3).
N_CHIPS = 4
N_CORES = 72
CORES_PER_CHIP = 18
SDRAM_PER_CHIP = 123_469_792
ROUTER_ENTRIES = 1023

#: SDRAM window of a chip as seen by the host (0x60000000, 128 MiB).
SDRAM_BASE = 0x6000_0000
SDRAM_SIZE = 128 * 1024 * 1024

MiB = 1024 * 1024

#: Separate app ids, so one test's leftovers cannot satisfy another's checks.
APP_SDRAM = 31
APP_ROUTES = 32
APP_FLOOD = 33


class _Records(logging.Handler):
    """Collects formatted log messages from the spinnman loggers."""

    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.messages: List[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        try:
            self.messages.append(record.getMessage())
        except Exception:  # pragma: no cover - never break the client
            self.messages.append(str(record.msg))


@pytest.fixture(scope="module")
def board(emulator, spinnman_writer, deadline):
    """Boot the emulator with spinnman and describe the machine.

    ``create_transceiver_from_hostname`` runs ``ensure_board_is_ready``:
    CMD_VER times out on the unbooted board, the 32 boot packets go to
    port 54321, CMD_VER is polled until SC&MP 4.x answers from a real chip
    position, then IPTAG TTO and CMD_INFO (SM ``base_transceiver.py``
    ``ensure_board_is_ready`` / ``_try_to_find_scamp_and_boot``).
    """
    records = _Records()
    sm_logger = logging.getLogger("spinnman")
    old_level = sm_logger.level
    sm_logger.setLevel(logging.INFO)
    sm_logger.addHandler(records)
    txrx = None
    try:
        start = time.monotonic()
        with deadline(90, "create_transceiver_from_hostname (boot)"):
            txrx = create_transceiver_from_hostname(emulator)
        boot_seconds = time.monotonic() - start
        with deadline(60, "get_machine_details"):
            machine = txrx.get_machine_details()
    except BaseException:
        if txrx is not None:
            txrx.close()
        raise
    finally:
        sm_logger.removeHandler(records)
        sm_logger.setLevel(old_level)
    # The mocked data view would otherwise invent a virtual 8x8 machine.
    spinnman_writer.set_machine(machine)
    try:
        yield SimpleNamespace(
            host=emulator, txrx=txrx, machine=machine,
            boot_log=list(records.messages), boot_seconds=boot_seconds)
    finally:
        txrx.close()


def _app_cores(machine) -> CoreSubsets:
    """Every application core (virtual 1..17) on every chip."""
    subsets = CoreSubsets()
    for chip in machine.chips:
        for p in chip.placable_processors_ids:
            subsets.add_processor(chip.x, chip.y, p)
    return subsets


def _states(txrx, cores: CoreSubsets) -> dict:
    """{(x, y, p): CPUState} read from the VCPU blocks (get_cpu_infos)."""
    infos = txrx.get_cpu_infos(cores)
    return {xyp: infos.get_cpu_info(*xyp).state for xyp in infos}


def _wait_all_in_state(txrx, cores: CoreSubsets, state: CPUState,
                       timeout: float) -> dict:
    """Poll get_cpu_infos until every core is in ``state``."""
    end = time.monotonic() + timeout
    while True:
        states = _states(txrx, cores)
        wrong = {xyp: s for xyp, s in states.items() if s is not state}
        if not wrong and len(states) == len(cores):
            return states
        if time.monotonic() > end:
            return states
        time.sleep(0.2)


def _routes(entries: Iterable[MulticastRoutingEntry]) -> List[str]:
    """Sorted "key/mask -> route word" strings, for readable diffs."""
    return sorted(f"key={e.key:#010x} mask={e.mask:#010x} "
                  f"route={e.spinnaker_route:#010x}" for e in entries)


# ---------------------------------------------------------------------------
def test_transceiver_boots_board_over_boot_port(board):
    """The board starts unbooted: spinnman's CMD_VER probe times out, it
    sends the boot image to 54321 and then finds SC&MP 4.x."""
    log = "\n".join(board.boot_log)
    assert "Attempting to boot machine" in log, (
        "spinnman never booted the board: CMD_VER was answered before any "
        f"boot packet (the emulator must ignore SCP while unbooted).\n{log}")
    assert "Found board with version" in log and "SC&MP 4." in log, log
    assert "Machine communication successful" in log, log


def test_machine_details(board):
    machine = board.machine
    assert (machine.width, machine.height) == (2, 2)
    assert machine.n_chips == N_CHIPS
    assert machine.total_cores == N_CORES
    assert (machine.boot_chip.x, machine.boot_chip.y) == (0, 0)
    eth = [(c.x, c.y, c.ip_address) for c in machine.ethernet_connected_chips]
    assert eth == [(0, 0, board.host)]
    for chip in machine.chips:
        where = f"chip ({chip.x}, {chip.y})"
        assert chip.n_processors == CORES_PER_CHIP, where
        assert chip.sdram == SDRAM_PER_CHIP, where
        assert chip.router.n_available_multicast_entries == ROUTER_ENTRIES, \
            where
        assert (chip.nearest_ethernet_x, chip.nearest_ethernet_y) == (0, 0), \
            where
    summary = machine.summary_string()
    assert f"{N_CHIPS} Chips" in summary and f"{N_CORES} cores" in summary, \
        summary


def test_app_cores_idle_after_boot(board, deadline):
    """Application cores must be IDLE after boot, or spinnman and FEC will
    not use them (spec §9 item 9)."""
    cores = _app_cores(board.machine)
    assert len(cores) == N_CHIPS * (CORES_PER_CHIP - 1)
    with deadline(60, "get_cpu_infos"):
        states = _states(board.txrx, cores)
    assert len(states) == len(cores)
    not_idle = {xyp: s for xyp, s in states.items() if s is not CPUState.IDLE}
    assert not not_idle


def test_sdram_alloc_write_read_every_chip(board, deadline):
    """malloc_sdram 1 MiB on each chip, write random bytes, read back.

    All chips are written before any is read, so a chip that aliases
    another's memory is caught.
    """
    txrx = board.txrx
    rng = random.Random(0x5EED)
    blocks = {}
    with deadline(60, "malloc_sdram"):
        for chip in board.machine.chips:
            addr = txrx.malloc_sdram(chip.x, chip.y, MiB, APP_SDRAM, tag=1)
            assert SDRAM_BASE <= addr and addr + MiB <= SDRAM_BASE + \
                SDRAM_SIZE, f"({chip.x}, {chip.y}): {addr:#x}"
            blocks[chip.x, chip.y] = (addr, rng.randbytes(MiB))
    with deadline(240, "write_memory 4 x 1 MiB"):
        for (x, y), (addr, data) in blocks.items():
            n_bytes, _ = txrx.write_memory(x, y, addr, data)
            assert n_bytes == MiB
    with deadline(240, "read_memory 4 x 1 MiB"):
        for (x, y), (addr, data) in blocks.items():
            got = bytes(txrx.read_memory(x, y, addr, MiB))
            assert len(got) == MiB, (x, y)
            if got != data:
                first = next(i for i in range(MiB) if got[i] != data[i])
                pytest.fail(
                    f"chip ({x}, {y}): read_memory differs from what was "
                    f"written, first at offset {first} (address "
                    f"{addr + first:#x}): wrote {data[first:first + 8].hex()}"
                    f" read {got[first:first + 8].hex()}")


def test_ip_tags(board, deadline):
    """set_ip_tag / get_tags / clear_ip_tag (CMD_IPTAG SET, TTO + GET x16,
    CLR)."""
    txrx = board.txrx
    with deadline(30, "ip tags"):
        stripped = IPTag(board.host, 0, 0, 1, "127.0.0.1", 54_001,
                         strip_sdp=True)
        plain = IPTag(board.host, 0, 0, 2, "127.0.0.1", 54_002,
                      strip_sdp=False)
        txrx.set_ip_tag(stripped)
        txrx.set_ip_tag(plain)

        tags = {t.tag: t for t in txrx.get_tags()}
        for want in (stripped, plain):
            got = tags.get(want.tag)
            assert isinstance(got, IPTag), (want.tag, tags)
            assert (got.board_address, got.ip_address, got.port,
                    got.strip_sdp) == (board.host, want.ip_address, want.port,
                                       want.strip_sdp), got

        txrx.clear_ip_tag(1)
        tags = {t.tag: t for t in txrx.get_tags()}
        assert 1 not in tags, tags
        assert isinstance(tags.get(2), IPTag), tags
        txrx.clear_ip_tag(2)
        tags = {t.tag: t for t in txrx.get_tags()}
        assert 1 not in tags and 2 not in tags, tags


ROUTES = [
    MulticastRoutingEntry(0x0001_0000, 0xFFFF_0000, RoutingEntry(
        processor_ids=[1, 2], link_ids=[0])),
    MulticastRoutingEntry(0x0002_0000, 0xFFFF_0000, RoutingEntry(
        processor_ids=[], link_ids=[3, 4])),
    MulticastRoutingEntry(0x0003_0100, 0xFFFF_FF00, RoutingEntry(
        processor_ids=[17], link_ids=[])),
    MulticastRoutingEntry(0x8000_0000, 0x8000_0000, RoutingEntry(
        processor_ids=list(range(18)), link_ids=list(range(6)))),
]


@pytest.mark.parametrize("xy", [(0, 0), (1, 1)],
                         ids=["chip00", "chip11"])
def test_multicast_routes(board, deadline, xy):
    """load_multicast_routes (WRITE to sdram_sys, ALLOC_RTR, RTR load) and
    get_multicast_routes (READ of sv->rtr_copy), then clear."""
    txrx = board.txrx
    x, y = xy
    want = _routes(ROUTES)
    with deadline(60, "multicast routes"):
        assert txrx.get_multicast_routes(x, y) == [], "table not empty"
        txrx.load_multicast_routes(x, y, ROUTES, APP_ROUTES)

        # sv->rtr_copy holds the route word as loaded: SARK's rtr_mc_set
        # (ST sark_hw.c) stores `route & 0x00ffffff` there.
        assert _routes(txrx.get_multicast_routes(x, y)) == want
        # The copy's "free" field carries 0x8000 | app id for every loaded
        # entry (rtr_mc_set); spinnman filters on its low byte (SM
        # get_routes_process.py `<2xBxIII`).
        assert _routes(txrx.get_multicast_routes(x, y, APP_ROUTES)) == want
        assert txrx.get_multicast_routes(x, y, APP_ROUTES + 1) == []

        txrx.clear_multicast_routes((x, y))
        assert txrx.get_multicast_routes(x, y) == []


def test_execute_flood_idle_lifecycle(board, idle_image, deadline):
    """execute_flood of the ``idle`` image on every application core and its
    state machine: READY -> START -> SYNC0 -> SYNC0 signal -> RUNNING ->
    stop_application -> IDLE."""
    txrx = board.txrx
    cores = _app_cores(board.machine)
    n_cores = len(cores)

    with deadline(120, "execute_flood + wait READY"):
        txrx.execute_flood(cores, str(idle_image), APP_FLOOD, wait=True)
        txrx.wait_for_cores_to_be_in_state(
            cores, APP_FLOOD, CPUState.READY, timeout=30)
    assert txrx.get_core_state_count(APP_FLOOD, CPUState.READY) == n_cores

    with deadline(60, "START -> SYNC0"):
        txrx.send_signal(APP_FLOOD, Signal.START)
        txrx.wait_for_cores_to_be_in_state(
            cores, APP_FLOOD, CPUState.SYNC0, timeout=30)
    assert txrx.get_core_state_count(APP_FLOOD, CPUState.SYNC0) == n_cores

    with deadline(60, "SYNC0 -> RUNNING"):
        txrx.send_signal(APP_FLOOD, Signal.SYNC0)
        txrx.wait_for_cores_to_be_in_state(
            cores, APP_FLOOD, CPUState.RUNNING, timeout=30)
    assert txrx.get_core_state_count(APP_FLOOD, CPUState.RUNNING) == n_cores
    with deadline(60, "get_cpu_infos"):
        infos = txrx.get_cpu_infos(cores)
    assert len(infos) == n_cores
    for xyp in infos:
        info = infos.get_cpu_info(*xyp)
        assert info.state is CPUState.RUNNING, info
        assert info.application_id == APP_FLOOD, info
    with deadline(60, "get_iobuf"):
        iobufs = list(txrx.get_iobuf(CoreSubsets([CoreSubset(1, 1, [1, 2])])))
    assert len(iobufs) == 2
    assert all("idle: initialised" in b.iobuf for b in iobufs), [b.iobuf for b in iobufs]

    with deadline(60, "stop_application -> IDLE"):
        txrx.stop_application(APP_FLOOD)
        states = _wait_all_in_state(txrx, cores, CPUState.IDLE, timeout=10)
    not_idle = {xyp: s for xyp, s in states.items() if s is not CPUState.IDLE}
    assert not not_idle and len(states) == n_cores
    assert txrx.get_core_state_count(APP_FLOOD, CPUState.RUNNING) == 0


def test_router_diagnostics(board, deadline):
    """get_router_diagnostics reads RTR_CONTROL, RTR_ESTAT and the 16 counters;
    clear_router_diagnostic_counters writes RTR_DGEN (0xF100002C)."""
    txrx = board.txrx
    with deadline(30, "router diagnostics"):
        diag = txrx.get_router_diagnostics(1, 0)
        assert diag.mon == 0 and diag.wait_1 == 0x40 and diag.wait_2 == 0   # SC&MP rtr_init
        assert len(diag.registers) == 16
        txrx.clear_router_diagnostic_counters((1, 0))
        assert all(r == 0 for r in txrx.get_router_diagnostics(1, 0).registers)


def test_discover_scamp_connections(board, deadline):
    """FEC's ``transceiver_generator`` then reads sv->ip_addr of each
    potential Ethernet chip and opens a second SCAMPConnection to it."""
    txrx = board.txrx
    before = len(txrx.get_connections())
    with deadline(30, "discover_scamp_connections"):
        txrx.discover_scamp_connections()
        assert len(txrx.get_connections()) == before + 1
        # The new connection works: machine dimensions and a VER via it.
        tags = txrx.get_tags()
    assert isinstance(tags, list)
