"""Application control: CMD_AR, CMD_AS, CMD_APP_COPY_RUN, CMD_SIG, CMD_COUNT
(scamp-app.c / scamp-cmd.c; protocols §3.4.7, §3.4.8, §3.4.10).

``id_op_mask`` = app_id << 24 | flags << 18 | core mask (17:0); flag bit 0
(bit 18) is WAIT. Virtual core 0 (the monitor) may not be named.
Counting is board-wide: the addressed chip asks the other chips by P2P and
answers once all have replied, or with RC_P2P_NOREPLY and the partial count. A
chip its P2P route reaches through chips of the same worker only is counted there
and then, without the frames (the answer is the same; a host polling the count
every few ms cost the worker ~260 us of CPU a poll, half of it in the frames).
"""
from construct import Int8ul, Int32ul, Padding, Struct

from spinn_emu import consts as C
from spinn_emu.consts import ScpRc
from spinn_emu.core.scamp.cmd_mem import peek_neighbour
from spinn_emu.core.scamp.dispatch import DEFER, err, ok
from spinn_emu.fabric import MAX_HOPS, FrameKind
from spinn_emu.router.p2p import P2P_MONITOR, P2P_NONE, p2p_lookup
from spinn_emu.protocol.scp import split_id_op_mask

CountRequest = Struct("req_id" / Int32ul, "app_id" / Int8ul, "app_mask" / Int8ul,
                      "state" / Int8ul, Padding(1))
CountReply = Struct("req_id" / Int32ul, "count" / Int32ul)
# the same definitions compiled (about 3x faster): a host polling the core count
# (spinnman, rig, sPyNNaker every few ms) sends these between all the chips
_CountRequestC = CountRequest.compile()
_CountReplyC = CountReply.compile()
COUNT_TIMEOUT = 0.2
COPY_CHUNK = 4096
SDRAM_SYS_SIZE = 0x40000          # the 256 KB system block at sv->sdram_sys


def start_app(chip, app_id, flags, core_mask, image_addr):
    """proc_start_app: load the selected cores from ``image_addr``."""
    for p in range(1, C.NUM_CPUS):
        if core_mask & (1 << p):
            chip.cores[p].load(app_id, bool(flags & 1), image_addr)


def cmd_ar(chip, req, ctx):
    app_id, flags, mask = split_id_op_mask(req.arg1)
    if mask & 1:
        return err(ScpRc.RC_ARG)
    start_app(chip, app_id, flags, mask, C.SDRAM_SYS)
    return ok()


def cmd_as(chip, req, ctx):
    app_id, flags, mask = split_id_op_mask(req.arg2)
    if mask & 1:
        return err(ScpRc.RC_ARG)
    chip.mem.check(req.arg1, 4)
    start_app(chip, app_id, flags, mask, req.arg1)
    return ok()


def cmd_app_copy_run(chip, req, ctx):
    """Copy ``arg2`` bytes of the neighbour's sdram_sys over link arg1 & 7,
    check the 29-bit word sum (arg1 >> 3, 0 = no check), then start."""
    link, checksum, length = req.arg1 & 7, req.arg1 >> 3, req.arg2
    app_id, flags, mask = split_id_op_mask(req.arg3)
    if link > 5 or length == 0 or length % 4 or length > SDRAM_SYS_SIZE or mask & 1:
        return err(ScpRc.RC_ARG)
    if link not in chip.links:
        return err(ScpRc.RC_TIMEOUT)
    chunks = {}
    offsets = list(range(0, length, COPY_CHUNK))
    state = {"left": len(offsets), "failed": False}

    def got(off, data):
        if state["failed"]:
            return
        if data is None:
            state["failed"] = True
            ctx.finish(err(ScpRc.RC_TIMEOUT))
            return
        chunks[off] = data
        state["left"] -= 1
        if state["left"] == 0:
            image = b"".join(chunks[o] for o in offsets)
            chip.mem.write(C.SDRAM_SYS, image)
            total = sum(int.from_bytes(image[i:i + 4], "little")
                        for i in range(0, len(image), 4)) & 0x1FFFFFFF
            if checksum and total != checksum:
                ctx.finish(err(ScpRc.RC_SUM, total))
                return
            start_app(chip, app_id, flags, mask, C.SDRAM_SYS)
            ctx.finish(ok())

    for off in offsets:
        n = min(COPY_CHUNK, length - off)
        peek_neighbour(chip, link, C.SDRAM_SYS + off, n, lambda d, o=off: got(o, d))
        if state["failed"]:
            break
    return DEFER


# --- signals ---------------------------------------------------------------------

def cmd_sig(chip, req, ctx):
    """arg1 = 0 MC (root chip only), 1 legacy P2P count (rig), 2 NN;
    arg2 = signal << 16 | app_mask << 8 | app_id."""
    from spinn_emu.chip import NnOp
    from spinn_emu.core.scamp.cmd_nn import sync_start_time
    kind = req.arg1
    if kind == 0:
        if not chip.is_eth:
            return err(ScpRc.RC_ARG)
        chip.flood(NnOp.SIGNAL, data=req.arg2, extra=sync_start_time())
        return ok()
    if kind == 2:
        chip.flood(NnOp.SIGNAL, data=req.arg2, extra=sync_start_time())
        return ok()
    if kind == 1:
        # SC&MP 3.x region count: arg2 = level << 26 | 1 << 22 | op << 20 |
        # state << 16 | app_mask << 8 | app_id, op 2 = count (rig count_cores_in_state).
        if (req.arg2 >> 20) & 3 != 2:
            return err(ScpRc.RC_ARG)
        state = (req.arg2 >> 16) & 0xF
        return board_count(chip, ctx, req.arg2 & 0xFF, (req.arg2 >> 8) & 0xFF, state)
    return err(ScpRc.RC_ARG)


def cmd_count(chip, req, ctx):
    """arg1 = app_id, arg2 = state: cores of the whole board in that state."""
    return board_count(chip, ctx, req.arg1 & 0xFF, 0xFF, req.arg2 & 0xFF)


def hosted_path(chip, dest):
    """The chip ``dest`` if the P2P tables route there from ``chip`` through chips of
    ``chip``'s own worker only (hop by hop, as the frames would go), else None."""
    cur = chip
    for _ in range(MAX_HOPS):
        if cur.me == dest:
            return cur
        code = p2p_lookup(cur.p2p, dest[0], dest[1])
        if code in (P2P_NONE, P2P_MONITOR):
            return None
        cur = cur.worker.hosted(cur.machine.neighbour(cur.me, code))
        if cur is None:
            return None
    return None


def board_count(chip, ctx, app_id, app_mask, state):
    if getattr(chip, "counting", False):
        return err(ScpRc.RC_P2P_BUSY)
    rid = chip.new_id()
    op = {"count": chip.count_cores(app_id, app_mask, state), "waiting": set()}
    payload = None
    missing = False
    for c in chip.machine.chips:
        if c == chip.me:
            continue
        here = hosted_path(chip, c)
        if here is not None and here.booted:        # (an unbooted chip ignores frames)
            op["count"] += here.count_cores(app_id, app_mask, state)
            continue
        if payload is None:
            payload = _CountRequestC.build(dict(req_id=rid, app_id=app_id, app_mask=app_mask,
                                                state=state))
        if chip.send_p2p(c, FrameKind.COUNT, payload):
            op["waiting"].add(c)
        else:
            missing = True

    def finish(timed_out=False):
        chip.pending.pop(rid, None)
        chip.counting = False
        chip.cancel(op.get("timer"))
        rc = ScpRc.RC_P2P_NOREPLY if (timed_out or missing) else ScpRc.RC_OK
        ctx.finish(ok(op["count"]) if rc == ScpRc.RC_OK else err(rc, op["count"]))

    if not op["waiting"]:
        finish()
        return DEFER
    op["finish"] = finish
    op["timer"] = chip.call_later(COUNT_TIMEOUT, finish, True)
    chip.pending[rid] = op
    chip.counting = True
    return DEFER


def p2p_count_frame(chip, kind, src, payload):
    if kind == FrameKind.COUNT:
        r = _CountRequestC.parse(payload)
        n = chip.count_cores(r.app_id, r.app_mask, r.state)
        chip.send_p2p(src, FrameKind.COUNT_REPLY,
                      _CountReplyC.build(dict(req_id=r.req_id, count=n)))
        return
    r = _CountReplyC.parse(payload)
    op = chip.pending.get(r.req_id)
    if op is None or src not in op["waiting"]:
        return
    op["waiting"].discard(src)
    op["count"] += r.count
    if not op["waiting"]:
        op["finish"]()
