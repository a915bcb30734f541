"""CMD_READ / CMD_WRITE / CMD_FILL (sark_base.c sark_cmd_read/write/fill) and
CMD_LINK_READ / CMD_LINK_WRITE (NN peek/poke of a neighbour, scamp-cmd.c).

READ/WRITE: arg1 address, arg2 length (<= 256), arg3 type (0 byte, 1 half,
2 word); the address and length must suit the type. FILL: arg1 address,
arg2 the 32-bit word, arg3 byte count, word aligned. Unmapped -> RC_ARG.
"""
from construct import GreedyBytes, Int8ul, Int32ul, Struct

from spinn_emu.consts import SDP_BUF_SIZE, ScpRc
from spinn_emu.core.scamp.dispatch import DEFER, err, ok
from spinn_emu.fabric import FrameKind
from spinn_emu.memory import MemoryFault

_ALIGN = {0: 1, 1: 2, 2: 4}

PeekRequest = Struct("req_id" / Int32ul, "addr" / Int32ul, "length" / Int32ul,
                     "data" / GreedyBytes)
PeekReply = Struct("req_id" / Int32ul, "ok" / Int8ul, "data" / GreedyBytes)
LINK_TIMEOUT = 0.25


def _check(addr, length, typ):
    if typ not in _ALIGN or length > SDP_BUF_SIZE:
        return False
    a = _ALIGN[typ]
    return addr % a == 0 and length % a == 0


def cmd_read(chip, req, ctx):
    if not _check(req.arg1, req.arg2, req.arg3):
        return err(ScpRc.RC_ARG)
    return ok(data=chip.mem.read(req.arg1, req.arg2))


def cmd_write(chip, req, ctx):
    if not _check(req.arg1, req.arg2, req.arg3):
        return err(ScpRc.RC_ARG)
    if len(req.data) < req.arg2:
        return err(ScpRc.RC_LEN)
    chip.mem.write(req.arg1, req.data[:req.arg2])
    return ok()


def cmd_fill(chip, req, ctx):
    if req.arg1 % 4 or req.arg3 % 4:
        return err(ScpRc.RC_ARG)
    chip.mem.fill(req.arg1, req.arg2, req.arg3)
    return ok()


# --- link peek/poke ------------------------------------------------------------

def _link_args(chip, req):
    link, addr, length = req.arg3, req.arg1, req.arg2
    if link > 5 or length > SDP_BUF_SIZE or addr % 4 or length % 4:
        return None
    return link, addr, length


def _over_link(chip, ctx, link, kind, payload_fields, on_reply):
    if link not in chip.links:
        return err(ScpRc.RC_TIMEOUT)
    rid = chip.new_id()
    payload = PeekRequest.build(dict(req_id=rid, **payload_fields))

    def timeout():
        if chip.pending.pop(rid, None) is not None:
            ctx.finish(err(ScpRc.RC_TIMEOUT))
    chip.pending[rid] = (on_reply, chip.call_later(LINK_TIMEOUT, timeout))
    if not chip.fabric.send_link(link, kind, payload):
        chip.cancel(chip.pending.pop(rid)[1])
        return err(ScpRc.RC_TIMEOUT)
    return DEFER


def cmd_link_read(chip, req, ctx):
    a = _link_args(chip, req)
    if a is None:
        return err(ScpRc.RC_ARG)
    link, addr, length = a
    return _over_link(chip, ctx, link, FrameKind.PEEK, dict(addr=addr, length=length, data=b""),
                      lambda r: ctx.finish(ok(data=r.data) if r.ok else err(ScpRc.RC_ARG)))


def cmd_link_write(chip, req, ctx):
    a = _link_args(chip, req)
    if a is None:
        return err(ScpRc.RC_ARG)
    link, addr, length = a
    if len(req.data) < length:
        return err(ScpRc.RC_LEN)
    return _over_link(chip, ctx, link, FrameKind.POKE,
                      dict(addr=addr, length=length, data=req.data[:length]),
                      lambda r: ctx.finish(ok() if r.ok else err(ScpRc.RC_ARG)))


def peek_neighbour(chip, link, addr, length, on_reply):
    """Read a neighbour's memory over ``link``; ``on_reply(bytes | None)``."""
    rid = chip.new_id()

    def timeout():
        if chip.pending.pop(rid, None) is not None:
            on_reply(None)
    chip.pending[rid] = (lambda r: on_reply(bytes(r.data) if r.ok else None),
                         chip.call_later(LINK_TIMEOUT, timeout))
    if not chip.fabric.send_link(link, FrameKind.PEEK,
                                 PeekRequest.build(dict(req_id=rid, addr=addr, length=length,
                                                        data=b""))):
        chip.cancel(chip.pending.pop(rid)[1])
        on_reply(None)


def link_frame(chip, kind, arrival_link, payload):
    """A neighbour's peek/poke (served by our 'router'), or the answer to ours."""
    if kind in (FrameKind.PEEK, FrameKind.POKE):
        r = PeekRequest.parse(payload)
        good, data = 1, b""
        try:
            if kind == FrameKind.PEEK:
                data = chip.mem.read(r.addr, r.length)
            else:
                chip.mem.write(r.addr, bytes(r.data))
        except MemoryFault:
            good = 0
        back = FrameKind.PEEK_REPLY if kind == FrameKind.PEEK else FrameKind.POKE_REPLY
        chip.fabric.send_link(arrival_link, back,
                              PeekReply.build(dict(req_id=r.req_id, ok=good, data=data)))
    else:
        r = PeekReply.parse(payload)
        entry = chip.pending.pop(r.req_id, None)
        if entry is not None:
            on_reply, timer = entry
            chip.cancel(timer)
            on_reply(r)
