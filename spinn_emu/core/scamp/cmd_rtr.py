"""CMD_RTR (scamp-cmd.c cmd_rtr; protocols §3.4.6).

arg1 = count << 16 | app_id << 8 | op. op 0 init (clear all, reset the
allocator); 1 clear arg2.. for count entries; 2 load ``count`` 16-byte
``{next, free, route, key, mask}`` entries from SDRAM at arg2 into slots
``next + arg3`` (count 0: the first entry's ``free``), the copy
recording the app_id in ``free``; 3 fixed route (24 bits) (arg2 bit 31 set: read it).
"""
from spinn_emu.consts import MC_TABLE_SIZE, SV_BASE, RtrOp, ScpRc
from spinn_emu.core.scamp.dispatch import err, ok
from spinn_emu.protocol.structs import RouterEntry, SV_OFF


def cmd_rtr(chip, req, ctx):
    op = req.arg1 & 0xFF
    app_id = (req.arg1 >> 8) & 0xFF
    count = (req.arg1 >> 16) & 0xFFFF
    if op == RtrOp.RTR_INIT:
        chip.mc.init(start=1)
        return ok()
    if op == RtrOp.RTR_CLEAR:
        if req.arg2 + count > MC_TABLE_SIZE:
            return err(ScpRc.RC_ARG)
        chip.mc.clear(req.arg2, count)
        return ok()
    if op == RtrOp.RTR_LOAD:
        if count == 0:                          # rtr_mc_load: count from the first entry
            count = RouterEntry.parse(chip.mem.read(req.arg2, 16)).free
        if count > MC_TABLE_SIZE:
            return err(ScpRc.RC_ARG)
        raw = chip.mem.read(req.arg2, 16 * count)
        entries = [RouterEntry.parse(raw[16 * i:16 * i + 16]) for i in range(count)]
        if any(e.next + req.arg3 >= MC_TABLE_SIZE for e in entries):
            return err(ScpRc.RC_ARG)
        for e in entries:
            chip.mc.set(e.next + req.arg3, e.key, e.mask, e.route, app_id)
        return ok()
    if op == RtrOp.RTR_FR:
        if req.arg2 & 0x80000000:
            return ok(chip.rtr.fixed_route & 0xFFFFFF)
        chip.rtr.fixed_route = req.arg2 & 0xFFFFFF           # rtr_fr_set: bottom 24 bits
        chip.mem.write_word(SV_BASE + SV_OFF["fr_copy"], req.arg2 & 0xFFFFFF)
        return ok()
    return err(ScpRc.RC_ARG)
