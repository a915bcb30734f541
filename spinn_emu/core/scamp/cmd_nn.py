"""CMD_NNP, CMD_FFD and what every chip does with an NN flood (scamp-nn.c;
protocols §3.4.9).

NNP arg1 is an NN key (opcode 27:24). SIG0 with payload op 5 signals an
application (spinnman's stop); FFS / FFCS / FFE and CMD_FFD are rig's
flood-fill load. FFCS keeps SC&MP 3.x's region filter, which rig relies on.
"""
import struct
import time

from spinn_emu import consts as C
from spinn_emu.consts import NnCmd, ScpRc
from spinn_emu.core.scamp.dispatch import err, ok
from spinn_emu.memory import MemoryFault
from spinn_emu.protocol.nn import chip_in_region, split_ffd_arg2, split_ffe_data
from spinn_emu.protocol.scp import split_signal_word


def cmd_nnp(chip, req, ctx):
    from spinn_emu.chip import NnOp
    op = (req.arg1 >> 24) & 0xF
    if op == NnCmd.NN_CMD_SIG0:
        if req.arg2 >> 28 == 5:                          # signal application
            chip.flood(NnOp.SIGNAL, data=req.arg2 & 0x0FFFFFFF, extra=sync_start_time())
    elif op == NnCmd.NN_CMD_FFS:
        chip.flood(NnOp.FFS, key=(req.arg1 >> 16) & 0xFF)
    elif op == NnCmd.NN_CMD_FFCS:
        chip.flood(NnOp.FFCS, key=req.arg1 & 0x3FFFF, data=req.arg2)
    elif op == NnCmd.NN_CMD_FFE:
        chip.flood(NnOp.FFE, key=req.arg1 & 0xFF, data=req.arg2)
    return ok()


def cmd_ffd(chip, req, ctx):
    """arg1 = forward << 24 | retry << 16 | pid; arg2 = block << 16 |
    (words - 1) << 8; arg3 = load address; data = the block."""
    from spinn_emu.chip import NnOp
    n = split_ffd_arg2(req.arg2)[1] * 4
    if len(req.data) < n:
        return err(ScpRc.RC_LEN)
    chip.mem.check(req.arg3, n)
    chip.flood(NnOp.FFD, key=req.arg3, extra=req.data[:n])
    return ok()


SYNC_LEAD = 0.010      # s between a SYNC signal leaving the root and tick 0 everywhere


def sync_start_time():
    """The common start time (CLOCK_MONOTONIC, shared by the worker processes)
    carried by a signal flood, for the tick engine's pacing."""
    return struct.pack("<d", time.monotonic() + SYNC_LEAD)


def signal_app(chip, word, t0=None, sync=0):
    """scamp-app.c signal_app on this chip (``sync``: the flood that carried it)."""
    sig, app_mask, app_id = split_signal_word(word)
    for p in range(1, C.NUM_CPUS):
        if (chip.core_app_id(p) & app_mask) == app_id:
            chip.cores[p].signal(sig)
    if sig == C.Signal.SIG_STOP:
        # after the cores have stopped (their last recordings and provenance written)
        chip.sdram_heap.free_id(app_id)
        chip.mc.free_id(app_id, 1)
    if sig in (C.Signal.SIG_SYNC0, C.Signal.SIG_SYNC1, C.Signal.SIG_CONT):
        chip.engine.kick(t0 if t0 is not None else time.monotonic(), sync)


def nn_rcv(chip, nn):
    from spinn_emu.chip import NnOp
    op = nn.op
    if op == NnOp.BOOT:
        extra = bytes(nn.extra)
        if len(extra) >= 8:
            chip.boot_now(extra[8:], struct.unpack("<d", extra[:8])[0])
    elif op == NnOp.SIGNAL:
        extra = bytes(nn.extra)
        signal_app(chip, nn.data, struct.unpack("<d", extra)[0] if len(extra) == 8 else None,
                   nn.flood_id)
    elif op == NnOp.FFS:
        chip.ff = {"pid": nn.key, "mask": 0}
    elif op == NnOp.FFCS:
        if getattr(chip, "ff", None) is not None and chip_in_region(chip.x, chip.y, nn.data):
            chip.ff["mask"] |= nn.key
    elif op == NnOp.FFD:
        try:
            chip.mem.write(nn.key, bytes(nn.extra))
        except MemoryFault:
            pass
    elif op == NnOp.FFE:
        ff = getattr(chip, "ff", None)
        chip.ff = None
        if ff is not None and ff["pid"] == nn.key and ff["mask"] & ~1:
            from spinn_emu.core.scamp.cmd_app import start_app
            app_id, flags = split_ffe_data(nn.data)
            start_app(chip, app_id, flags, ff["mask"] & ~1, C.SDRAM_SYS)
