"""CMD_COUNT over a whole board's chips (protocols §3.4.8): the chips a worker hosts
itself are counted without P2P count frames, the others by frames; the answer is the
same either way, and partial (RC_P2P_NOREPLY) when a chip cannot answer."""
import struct
import time

import pytest

from spinn_emu.core.scamp.dispatch import scp_dispatch
from spinn_emu.fabric import FrameKind
from spinn_emu.machine import Machine
from spinn_emu.protocol.sdp import SdpMessage
from spinn_emu.protocol.structs import VCPU_OFF_APP_ID, VCPU_OFF_CPU_STATE
from spinn_emu.worker import Worker, WorkerConfig

CMD_COUNT, RC_OK, RC_P2P_NOREPLY = 15, 0x80, 0x8B
RUN, APP = 7, 30
VCPU_SYSRAM, VCPU_SIZE = 0x7000, 128          # vcpu blocks at SysRAM 0xE5007000


def _board(tmp_path, placement=None):
    m = Machine.spinn3()
    w = Worker(WorkerConfig(m, str(tmp_path), 0, placement or {}, booted=True))
    if placement:
        w.transport.dead.update(set(placement.values()) - {0})   # never started
    return m, w


def _running(chip, cores):
    for p in cores:
        base = VCPU_SYSRAM + VCPU_SIZE * p
        chip.mem.sysram[base + VCPU_OFF_APP_ID] = APP
        chip.mem.sysram[base + VCPU_OFF_CPU_STATE] = RUN


def _count(w, m):
    root = w.chips[m.index((0, 0))]
    out, frames = [], []
    root.route_sdp = out.append
    for chip in w.chips.values():
        send = chip.send_p2p
        chip.send_p2p = (lambda dest, kind, *a, _send=send, **kw:
                         (frames.append(kind), _send(dest, kind, *a, **kw))[1])
    raw = struct.pack("<HHIII", CMD_COUNT, 5, APP, RUN, 0)
    scp_dispatch(root, SdpMessage(0x87, 0xFF, 0, 0xFF, 0, 0, 0, 0, raw))
    end = time.monotonic() + 2                  # (a frame not answered: COUNT_TIMEOUT)
    while not out and time.monotonic() < end:
        w.run_due()
        time.sleep(0.001)
    (rep,) = out
    rc, seq, n = struct.unpack_from("<HHI", rep.data)
    return rc, n, frames


def test_a_worker_counts_the_chips_it_hosts_without_frames(tmp_path):
    m, w = _board(tmp_path)
    try:
        for (x, y), cores in {(0, 0): [1, 2], (1, 0): [3], (1, 1): [1, 4, 5], (0, 1): []}.items():
            _running(w.chips[m.index((x, y))], cores)
        rc, n, frames = _count(w, m)
        assert (rc, n) == (RC_OK, 6)
        assert FrameKind.COUNT not in frames
    finally:
        w.close()


def test_chips_of_a_worker_that_is_gone_make_the_count_partial(tmp_path):
    m, w = _board(tmp_path, {(0, 0): 0, (1, 0): 0, (0, 1): 0, (1, 1): 1})
    try:
        _running(w.chips[m.index((0, 0))], [1, 2])
        _running(w.chips[m.index((1, 0))], [3])
        rc, n, frames = _count(w, m)
        assert (rc, n) == (RC_P2P_NOREPLY, 3)
        assert frames == [FrameKind.COUNT]          # to (1, 1) alone, refused
    finally:
        w.close()


@pytest.mark.parametrize("unbooted", [(1, 0), (1, 1)])
def test_an_unbooted_chip_is_not_counted(tmp_path, unbooted):
    m, w = _board(tmp_path)
    try:
        w.chips[m.index(unbooted)].booted = False
        rc, n, _ = _count(w, m)
        assert rc == RC_P2P_NOREPLY
    finally:
        w.close()
