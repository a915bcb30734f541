"""CMD_ALLOC (scamp-cmd.c cmd_alloc; protocols §3.4.5).

arg1 = extra_flags << 16 | app_id << 8 | op. SDRAM comes from SARK's heap
(8-byte block header before each pointer); router entries from the
rtr_copy allocator (entries 1..1023).
"""
from spinn_emu.consts import ALLOC_TAG_RETRY, AllocOp, MC_TABLE_SIZE, ScpRc
from spinn_emu.core.scamp.dispatch import err, ok


def cmd_alloc(chip, req, ctx):
    op = req.arg1 & 0xFF
    app_id = (req.arg1 >> 8) & 0xFF
    flags = (req.arg1 >> 16) & 0xFFFF
    heap = chip.sdram_heap
    if op == AllocOp.ALLOC_SDRAM:
        size, tag = req.arg2, req.arg3
        return ok(heap.alloc(size, app_id, tag, retry=bool(flags & ALLOC_TAG_RETRY)))
    if op == AllocOp.FREE_SDRAM:
        return ok() if heap.free(req.arg2) else err(ScpRc.RC_ARG)
    if op == AllocOp.FREE_SDRAM_ID:
        return ok(heap.free_id(app_id))
    if op == AllocOp.ALLOC_RTR:
        n = req.arg2
        return ok(chip.mc.alloc(n, app_id) if 0 < n < MC_TABLE_SIZE else 0)
    if op == AllocOp.FREE_RTR:
        if not chip.mc.is_allocated(req.arg2):
            return err(ScpRc.RC_ARG)
        chip.mc.free(req.arg2, req.arg3)
        return ok()
    if op == AllocOp.FREE_RTR_ID:
        return ok(chip.mc.free_id(app_id, req.arg2))
    if op == AllocOp.SDRAM_SPACE:
        return ok(heap.free_bytes, heap.max_free())
    if op == AllocOp.HEAP_TAG_PTR:
        return ok(heap.tag_ptr(app_id, req.arg2) if req.arg2 <= 255 else 0)
    return err(ScpRc.RC_ARG)
