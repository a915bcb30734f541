"""scamp_debug / sark_debug: decode an SCP request, call its handler, reply.

Handler contract (SC&MP's ``uint cmd_X(sdp_msg_t *msg)`` in Python):
``handler(chip, req, ctx) -> Reply | DEFER``. A handler returns the return
code, the argument words the command returns and its data; it never touches
sockets or links. A handler that must wait (a P2P count, a link peek)
returns :data:`DEFER` and later calls ``ctx.finish(reply)``.
"""
import logging
from typing import NamedTuple

from spinn_emu.consts import SDPF_REPLY, ScpCmd, ScpRc
from spinn_emu.memory import MemoryFault
from spinn_emu.protocol.errors import ProtocolError
from spinn_emu.protocol.scp import ScpReply, decode_request, encode_reply
from spinn_emu.protocol.sdp import SdpMessage

log = logging.getLogger("spinn_emu.scamp")


class Reply(NamedTuple):
    rc: int
    args: tuple = ()
    data: bytes = b""


DEFER = object()


def ok(*args, data=b""):
    return Reply(ScpRc.RC_OK, tuple(args), data)


def err(rc, *args):
    return Reply(rc, tuple(args))


class Ctx:
    """What a handler may know of its request beyond the SCP words."""
    __slots__ = ("chip", "msg", "seq", "core", "done")

    def __init__(self, chip, msg, seq, core=0):
        self.chip, self.msg, self.seq, self.core, self.done = chip, msg, seq, core, False

    def finish(self, rep):
        if not self.done:
            self.done = True
            send_reply(self.chip, self.msg, self.seq, rep)


def send_reply(chip, msg, seq, rep):
    """Build the reply SC&MP would (scamp-3.c return_msg) and route it."""
    if not msg.flags & SDPF_REPLY:
        return
    data = encode_reply(ScpReply(rep.rc, seq, rep.args, rep.data))
    reply = SdpMessage(msg.flags & ~SDPF_REPLY & 0xFF, msg.tag, msg.srce_port_cpu,
                       msg.dest_port_cpu, msg.srce_x, msg.srce_y, chip.x, chip.y, data)
    chip.route_sdp(reply)


def _handlers():
    from spinn_emu.core.scamp import (cmd_alloc, cmd_app, cmd_info, cmd_iptag, cmd_mem,
                                      cmd_misc, cmd_nn, cmd_rtr)
    scamp = {
        ScpCmd.CMD_VER: cmd_info.cmd_ver,
        ScpCmd.CMD_READ: cmd_mem.cmd_read,
        ScpCmd.CMD_WRITE: cmd_mem.cmd_write,
        ScpCmd.CMD_FILL: cmd_mem.cmd_fill,
        ScpCmd.CMD_COUNT: cmd_app.cmd_count,
        ScpCmd.CMD_REMAP: cmd_misc.cmd_remap,
        ScpCmd.CMD_LINK_READ: cmd_mem.cmd_link_read,
        ScpCmd.CMD_LINK_WRITE: cmd_mem.cmd_link_write,
        ScpCmd.CMD_AR: cmd_app.cmd_ar,
        ScpCmd.CMD_NNP: cmd_nn.cmd_nnp,
        ScpCmd.CMD_APP_COPY_RUN: cmd_app.cmd_app_copy_run,
        ScpCmd.CMD_SIG: cmd_app.cmd_sig,
        ScpCmd.CMD_FFD: cmd_nn.cmd_ffd,
        ScpCmd.CMD_AS: cmd_app.cmd_as,
        ScpCmd.CMD_LED: cmd_misc.cmd_led,
        ScpCmd.CMD_IPTAG: cmd_iptag.cmd_iptag,
        ScpCmd.CMD_ALLOC: cmd_alloc.cmd_alloc,
        ScpCmd.CMD_RTR: cmd_rtr.cmd_rtr,
        ScpCmd.CMD_INFO: cmd_info.cmd_info,
        ScpCmd.CMD_SYNC: cmd_misc.cmd_sync,
    }
    # SARK on an application core answers the memory commands and VER only.
    sark = {c: scamp[c] for c in (ScpCmd.CMD_VER, ScpCmd.CMD_READ, ScpCmd.CMD_WRITE,
                                  ScpCmd.CMD_FILL)}
    return scamp, sark


_TABLES = None


def tables():
    global _TABLES
    if _TABLES is None:
        _TABLES = _handlers()
    return _TABLES


def scp_dispatch(chip, msg, core=0):
    """scamp_debug (core 0) or sark_debug (core > 0)."""
    raw = msg.data
    seq = int.from_bytes(raw[2:4], "little") if len(raw) >= 4 else 0
    ctx = Ctx(chip, msg, seq, core)
    try:
        req = decode_request(raw)
    except ProtocolError:
        ctx.finish(err(ScpRc.RC_LEN))
        return
    handler = tables()[0 if core == 0 else 1].get(req.cmd_rc)
    if handler is None:
        ctx.finish(err(ScpRc.RC_CMD))
        return
    try:
        rep = handler(chip, req, ctx)
    except MemoryFault:
        rep = err(ScpRc.RC_ARG)
    except Exception:                                   # a bug must not kill the chip
        log.exception("chip %s: handler for command %d failed", chip.me, req.cmd_rc)
        rep = err(ScpRc.RC_ARG)
    if rep is not DEFER:
        ctx.finish(rep)
