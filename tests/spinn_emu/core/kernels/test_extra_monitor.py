"""FEC's data speed-up protocol as the emulated extra monitor and gatherer speak it
(spinn_emu/core/kernels/extra_monitor.py): data in with missing sequences, data out
with resends, reinjection status, and random bytes on every port."""
import random
import struct
from types import SimpleNamespace

import pytest

from spinn_emu.core.kernels import extra_monitor as X
from spinn_emu.protocol.scp import ScpRequest, decode_request, encode_request
from spinn_emu.protocol.sdp import SdpMessage


class Mem:
    def __init__(self):
        self.data = bytearray(1 << 16)

    def read(self, addr, n):
        from spinn_emu.memory import MemoryFault
        if addr < 0x1000 or addr + n > 0x1000 + len(self.data):
            raise MemoryFault(f"0x{addr:08x} unmapped")
        return bytes(self.data[addr - 0x1000:addr - 0x1000 + n])

    def write(self, addr, b):
        self.data[addr - 0x1000:addr - 0x1000 + len(b)] = b


def kernel(cls, x=0, y=0):
    sent, replies = [], []
    chip = SimpleNamespace(route_sdp=sent.append, x=x, y=y, mem=Mem(),
                           machine=SimpleNamespace(eth_chip=(0, 0)))
    core = SimpleNamespace(chip=chip, p=1, log=lambda s: None,
                           write_vcpu=lambda off, w: None)
    k = cls(core)
    k._reinjection_init()
    k.out, k.din, k.tag, k.tid = None, None, 3, 0
    k._reply = lambda msg, req, rep: replies.append(rep)
    return k, sent, replies


def sdp(port, data):
    return SdpMessage(0x07, 0xFF, (port << 5) | 1, 0xFF, 0, 0, 0, 0, bytes(data))


def words(*w):
    return struct.pack(f"<{len(w)}I", *w)


def data_in(k, addr, xy, block, skip=()):
    n = -(-len(block) // X.DATA_IN_BYTES)
    k.on_sdp(sdp(6, words(X.SEND_DATA_TO_LOCATION, 7, addr, xy, n - 1)))
    for s in range(n):
        if s not in skip:
            k.on_sdp(sdp(6, words(X.SEND_SEQ_DATA, 7, s)
                         + block[s * X.DATA_IN_BYTES:(s + 1) * X.DATA_IN_BYTES]))
    k.on_sdp(sdp(6, words(X.SEND_TELL, 7)))
    return n


def test_data_in_to_this_chip_and_to_another():
    g, sent, _ = kernel(X.DataSpeedUpGatherer)
    block = bytes(random.Random(1).randrange(256) for _ in range(1000))
    data_in(g, 0x2000, 0, block)
    assert g.core.chip.mem.read(0x2000, 1000) == block
    assert sent[-1].data == words(X.RECEIVE_FINISHED, 7) and sent[-1].tag == 3
    sent.clear()
    data_in(g, 0x3000, (1 << 16) | 1, block)         # chip (1, 1): SCP WRITEs over P2P
    writes = [m for m in sent if (m.dest_x, m.dest_y) == (1, 1)]
    assert all(m.flags == 0x07 and m.dest_port_cpu == 0 for m in writes)
    got = b"".join(decode_request(m.data).data for m in writes)
    assert got == block and decode_request(writes[0].data).arg1 == 0x3000
    assert sent[-1].data == words(X.RECEIVE_FINISHED, 7)


def test_data_in_missing_sequences_are_asked_for_again():
    g, sent, _ = kernel(X.DataSpeedUpGatherer)
    block = bytes(range(256)) * 4
    n = data_in(g, 0x2000, 0, block, skip=(1, 3))
    assert sent[-1].data == words(X.RECEIVE_MISSING_SEQ_DATA, 7, 1, 3, X.MISSING_END)
    for s in (1, 3):
        g.on_sdp(sdp(6, words(X.SEND_SEQ_DATA, 7, s)
                     + block[s * X.DATA_IN_BYTES:(s + 1) * X.DATA_IN_BYTES]))
    g.on_sdp(sdp(6, words(X.SEND_TELL, 7)))
    assert sent[-1].data == words(X.RECEIVE_FINISHED, 7) and n == 4
    assert g.core.chip.mem.read(0x2000, len(block)) == block


def test_data_out_streams_the_block_then_resends_what_is_missing():
    m, sent, _ = kernel(X.ExtraMonitor, x=1, y=0)
    block = bytes(random.Random(2).randrange(256) for _ in range(600))
    m.core.chip.mem.write(0x4000, block)
    m.on_sdp(sdp(5, words(X.START_SENDING, 9, 0x4000, 600)))
    assert len(sent) == 3
    assert all((p.dest_x, p.dest_y, p.dest_port_cpu) == (0, 0, X.FIXED_ROUTE_PORT << 5)
               for p in sent)
    heads = [struct.unpack_from("<II", p.data) for p in sent]
    assert heads == [(0, 9), (1, 9), (2 | X.LAST_FLAG, 9)]
    assert b"".join(p.data[8:] for p in sent) == block
    sent.clear()
    m.on_sdp(sdp(5, words(X.START_MISSING_SEQ, 9, 1, 1)))
    assert struct.unpack_from("<II", sent[0].data) == (1, 9)
    assert sent[0].data[8:] == block[264:528]
    assert sent[-1].data == words(X.LAST_FLAG | 3, 9)           # the end marker


def test_reinjection_status_reports_what_was_set():
    m, _, replies = kernel(X.ExtraMonitor)
    m.on_sdp(sdp(4, encode_request(ScpRequest(X.SET_WAIT1, 1, 0x2F))))
    m.on_sdp(sdp(4, encode_request(ScpRequest(X.SET_PACKET_TYPES, 2, 1, 0, 0, b"\0"))))
    m.on_sdp(sdp(4, encode_request(ScpRequest(X.GET_STATUS, 3))))
    status = struct.unpack("<10I", replies[-1].data)
    assert status[0] == 0x2F and status[8] == X.FLAG_MC


@pytest.mark.parametrize("cls", [X.ExtraMonitor, X.DataSpeedUpGatherer])
def test_random_bytes_on_every_port_never_raise(cls):
    rnd = random.Random(3)
    k, _, _ = kernel(cls)
    for _ in range(3000):
        n = rnd.choice([0, 1, 4, 7, 8, 11, 12, 16, 20, rnd.randrange(300)])
        body = bytearray(rnd.randrange(256) for _ in range(n))
        if n >= 4 and rnd.random() < 0.7:           # a known command, random rest
            cmd = rnd.choice([100, 200, 1000, 1001, 2000, 2001, 0, 3, 6, 7])
            body[0:4] = struct.pack("<I", cmd)
        if n >= 20 and rnd.random() < 0.5:           # sizes that could ask for a lot
            body[12:20] = struct.pack("<II", rnd.randrange(1 << 32), rnd.randrange(1 << 32))
        k.on_sdp(sdp(rnd.choice([1, 3, 4, 5, 6, 7]), body))


def test_transfers_beyond_a_chips_memory_are_refused_not_run():
    g, sent, _ = kernel(X.DataSpeedUpGatherer)
    g.on_sdp(sdp(6, words(X.SEND_DATA_TO_LOCATION, 5, 0x2000, 0, 0xFFFFFFFF)))
    g.on_sdp(sdp(6, words(X.SEND_TELL, 5)))                    # no 4-billion-entry list
    assert sent == [] and g.din is None
    m, sent, _ = kernel(X.ExtraMonitor)
    m.on_sdp(sdp(5, words(X.START_SENDING, 5, 0x1000, 0xFFFFFFFF)))
    assert sent == []
