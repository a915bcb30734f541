"""A lone Chip(1,1) (no board, no UDP) whose SCP replies are captured.

Requests are built and replies decoded here with ``struct`` straight from
protocols §2-§3 (not with the emulator's own codecs), so the handlers'
whole decode -> handle -> encode path is under test. The ``chip`` fixture is in
``tests/spinn_emu/core/conftest.py``.
"""
import struct

import pytest

from spinn_emu.core.scamp.dispatch import scp_dispatch
from spinn_emu.core.scamp.route_msg import proc_route_msg
from spinn_emu.protocol.sdp import SdpMessage


class Reply:
    def __init__(self, msg, n_args):
        self.msg = msg
        raw = msg.data
        self.raw = raw
        self.rc, self.seq = struct.unpack_from("<HH", raw, 0)
        n_args = min(n_args, (len(raw) - 4) // 4)       # an error reply carries none
        self.args = struct.unpack_from(f"<{n_args}I", raw, 4) if n_args else ()
        self.data = raw[4 + 4 * n_args:]

    @property
    def arg1(self):
        return self.args[0]

    @property
    def payload_len(self):
        """Bytes after seq (protocols §2.4 ``len``)."""
        return len(self.raw) - 4


class Scp:
    """Send SCP to the chip as the host would (via the Ethernet chip, so the
    request's source is (0,0) port 7 cpu 31) and collect the reply."""

    def __init__(self, chip):
        self.chip = chip
        self.out = []
        self.seq = 0x1230
        chip.route_sdp = self.out.append        # the reply's next hop, captured

    def message(self, data, cpu=0, port=0, flags=0x87, tag=0xFF):
        c = self.chip
        return SdpMessage(flags, tag, (port << 5) | cpu, 0xFF, c.x, c.y, 0, 0, data)

    def send(self, data, cpu=0, port=0, flags=0x87, via_route=False):
        self.out.clear()
        msg = self.message(data, cpu, port, flags)
        if via_route:
            proc_route_msg(self.chip, msg)
        else:
            scp_dispatch(self.chip, msg, cpu)
        return msg

    def call(self, cmd, arg1=0, arg2=0, arg3=0, data=b"", n_args=0, cpu=0, port=0,
             via_route=False):
        self.seq = (self.seq + 1) & 0xFFFF
        raw = struct.pack("<HHIII", cmd, self.seq, arg1 & 0xFFFFFFFF, arg2 & 0xFFFFFFFF,
                          arg3 & 0xFFFFFFFF) + data
        req = self.send(raw, cpu, port, via_route=via_route)
        assert len(self.out) == 1, f"expected exactly one reply, got {self.out}"
        rep = Reply(self.out[0], n_args)
        check_reply_header(self.chip, req, rep.msg)
        assert rep.seq == self.seq
        return rep


def check_reply_header(chip, req, rep):
    """protocols §2.4: how SC&MP turns a request into its reply."""
    assert rep.flags == req.flags & ~0x80 & 0xFF
    assert rep.dest_port_cpu == req.srce_port_cpu == 0xFF
    assert rep.srce_port_cpu == req.dest_port_cpu
    assert (rep.dest_x, rep.dest_y) == (req.srce_x, req.srce_y)
    assert (rep.srce_x, rep.srce_y) == (chip.x, chip.y)      # real coordinates


@pytest.fixture
def scp(chip):
    return Scp(chip)
