"""The multicast routing table and SARK's router-entry allocator.

Two copies exist, as on a chip (chip-and-kernels §2.2, protocols §3.4.6):

* the hardware table: key CAM, mask CAM and 24-bit route RAM (1024 entries),
  mapped at RTR_BASE + 0x8000 / 0xC000 / 0x4000;
* SARK's shadow ``rtr_copy`` (1025 x 16-byte ``{next, free, route, key,
  mask}``) in the system heap, holding the 24-bit route with the app_id in
  ``free`` (rtr_mc_set), whose ``next``/``free`` fields are also the
  allocator's block list
  (``sark_alloc.c``: rtr_alloc_id / rtr_free / rtr_free_id / rtr_alloc_max).
"""
import logging

import numpy as np

from spinn_emu.consts import MC_TABLE_SIZE, RTR_ALLOC_FIRST

log = logging.getLogger("spinn_emu.router")

RTR_ALLOC_LAST = MC_TABLE_SIZE          # 1024
FREE_KEY = 0xFFFFFFFF                   # rtr_mc_clear: never matches
FREE_MASK = 0x00000000
FREE_ROUTE = 0xFF000000
_APP_FREE_MASK = 0xE0FF                 # rtr_free_id's FREE_MASK

def _step(blk, nxt, chain):
    """The next block of a walk along ``chain`` ("next" or "free") of the rtr_copy,
    which a host may have overwritten (it is SysRAM-heap memory): a link that does
    not lead forward to an entry of the table ends the walk (0) with a logged
    error, so no walk can loop (SARK's own would; the chip's watchdog saves it)."""
    if nxt == 0 or blk < nxt <= RTR_ALLOC_LAST:
        return nxt
    log.error("router allocator: rtr_copy[%d].%s = %d is not a later entry (the copy "
              "was overwritten): walk ended", blk, chain, nxt)
    return 0


RTR_ENTRY_DTYPE = np.dtype([("next", "<u2"), ("free", "<u2"), ("route", "<u4"),
                            ("key", "<u4"), ("mask", "<u4")])


class McTable:
    """Hardware MC table plus its SARK copy and allocator."""

    def __init__(self):
        self.key = np.full(MC_TABLE_SIZE, FREE_KEY, np.uint32)
        self.mask = np.zeros(MC_TABLE_SIZE, np.uint32)
        self.route = np.zeros(MC_TABLE_SIZE, np.uint32)
        self.copy = np.zeros(MC_TABLE_SIZE + 1, RTR_ENTRY_DTYPE)
        self.rtr_free = RTR_ALLOC_FIRST     # sv->rtr_free
        self.version = 0                    # bumped whenever the hardware table changes
        self.init()

    def touched(self, _off=0, _len=0):
        """Memory write hook of the table RAMs (SCP WRITE straight into them)."""
        self.version += 1

    # --- rtr_mc_init / rtr_mc_clear / rtr_mc_set -------------------------------
    def init(self, start=0):
        """rtr_mc_init: clear entries from ``start`` (CMD_RTR op 0 keeps entry
        0, SC&MP's own) and reset the allocator."""
        self.clear(start, MC_TABLE_SIZE - start)
        self.copy["next"] = 0
        self.copy["free"] = 0
        self.copy["route"][MC_TABLE_SIZE] = FREE_ROUTE
        self.copy["next"][RTR_ALLOC_FIRST] = RTR_ALLOC_LAST
        self.rtr_free = RTR_ALLOC_FIRST

    def clear(self, start, count):
        self.version += 1
        end = start + count
        self.key[start:end] = FREE_KEY
        self.mask[start:end] = FREE_MASK
        self.route[start:end] = 0
        self.copy["key"][start:end] = FREE_KEY
        self.copy["mask"][start:end] = FREE_MASK
        self.copy["route"][start:end] = FREE_ROUTE

    def set(self, entry, key, mask, route, app_id, virt_cpu=0):
        """rtr_mc_set: the copy keeps the 24-bit route and, in ``free``,
        ``0x8000 + (virt_cpu << 8) + app_id`` (where spinnman and rig read
        the app_id)."""
        self.version += 1
        self.key[entry] = key
        self.mask[entry] = mask
        self.route[entry] = route & 0xFFFFFF
        self.copy["key"][entry] = key
        self.copy["mask"][entry] = mask
        self.copy["route"][entry] = route & 0xFFFFFF
        self.copy["free"][entry] = 0x8000 + ((virt_cpu & 0x1F) << 8) + (app_id & 0xFF)

    # --- allocator -------------------------------------------------------------
    def alloc(self, size, app_id):
        """rtr_alloc_id: first entry of a block of ``size`` entries, or 0."""
        if size == 0:
            return 0
        nxt_f, free_f = self.copy["next"], self.copy["free"]
        prev, blk = 0, _step(0, self.rtr_free, "free")
        while blk != 0:
            nxt = _step(blk, int(nxt_f[blk]), "next")
            new = blk + size
            if nxt == 0 or new > nxt:
                prev, blk = blk, _step(blk, int(free_f[blk]), "free")
                continue
            if new < nxt:
                nxt_f[new] = nxt
                nxt_f[blk] = new
                free_f[new] = free_f[blk]
                free_f[blk] = new
            if prev:
                free_f[prev] = free_f[blk]
            else:
                self.rtr_free = int(free_f[blk])
            free_f[blk] = (app_id & 0xFF) | 0x8000
            return blk
        return 0

    def is_allocated(self, entry):
        return (RTR_ALLOC_FIRST <= entry < RTR_ALLOC_LAST
                and int(self.copy["free"][entry]) & 0x8000 != 0
                and int(self.copy["next"][entry]) != 0)

    def free(self, entry, clear):
        """rtr_free: release the block starting at ``entry``."""
        if not (RTR_ALLOC_FIRST <= entry < RTR_ALLOC_LAST):
            return
        nxt_f, free_f = self.copy["next"], self.copy["free"]
        if clear:
            self.clear(entry, int(nxt_f[entry]) - entry)
        prev, nxt = 0, _step(0, self.rtr_free, "free")
        while nxt != 0:
            if entry < nxt:
                break
            prev, nxt = nxt, _step(nxt, int(free_f[nxt]), "free")
        if prev == entry:
            return                                  # already free
        free_f[entry] = nxt
        if prev:
            free_f[prev] = entry
        else:
            self.rtr_free = entry
        if nxt != 0 and nxt_f[entry] == nxt:
            nxt_f[entry] = nxt_f[nxt]
            free_f[entry] = free_f[nxt]
        if prev != 0 and nxt_f[prev] == entry:
            nxt_f[prev] = nxt_f[entry]
            free_f[prev] = free_f[entry]

    def free_id(self, app_id, clear):
        """rtr_free_id: free every block of ``app_id``; returns the block count."""
        nxt_f, free_f = self.copy["next"], self.copy["free"]
        want = (app_id & 0xFF) | 0x8000
        blk, count = RTR_ALLOC_FIRST, 0
        while blk != 0 and _step(blk, int(nxt_f[blk]), "next") != 0:
            if int(free_f[blk]) & _APP_FREE_MASK == want:
                self.free(blk, clear)
                count += 1
            blk = _step(blk, int(nxt_f[blk]), "next")
        return count

    def max_free(self):
        """rtr_alloc_max: the largest free block (1023 when empty)."""
        nxt_f, free_f = self.copy["next"], self.copy["free"]
        best, blk = 0, _step(0, self.rtr_free, "free")
        while blk != 0:
            nxt = _step(blk, int(nxt_f[blk]), "next")
            if nxt != 0:
                best = max(best, nxt - blk)
            blk = _step(blk, int(free_f[blk]), "free")
        return best
