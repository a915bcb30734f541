"""A chip's address space: SDRAM, SysRAM, router registers, with their aliases.

* SDRAM (128 MiB) at 0x60000000 (buffered) and 0x70000000 (unbuffered) is held
  sparsely in 4 KiB pages; a page written with a single repeated word (FILL)
  is kept as that word, so resident memory does not grow with the address
  space (issue 2).
* SysRAM (32 KiB) at 0xE5000000 / 0xF5000000 holds sv (0xE5007F00) and the
  vcpu blocks (0xE5007000).
* Device regions (the router's registers, its MC table RAMs and the P2P
  table) are *overlays*: numpy arrays whose bytes are the register file, with
  an optional write hook.

Aliases fold to the buffered address before lookup (protocols §9 item 8).
Any access outside mapped memory raises :class:`MemoryFault` (RC_ARG).
"""
import bisect

import numpy as np

from spinn_emu.consts import (SDRAM_BASE_BUF, SDRAM_SIZE, SYSRAM_BASE_BUF,
                              SYSRAM_SIZE)

PAGE = 4096
_PAGE_MASK = PAGE - 1


class MemoryFault(Exception):
    """An access touched an address no memory answers to."""


def canonical(addr):
    """Fold the unbuffered aliases (0x7..., 0xF1..., 0xF5...) onto the buffered ones."""
    top = addr >> 28
    if top == 0x7:
        return addr - 0x10000000
    if top == 0xF:
        return addr - 0x10000000
    return addr


class Memory:
    """One chip's memory. All addresses are 32-bit SpiNNaker addresses."""

    def __init__(self):
        self._pages = {}                      # page index -> bytearray | int (fill word)
        self.sysram = bytearray(SYSRAM_SIZE)
        self._overlays = []                   # sorted (start, end, u8 view, hook)
        self._ov_starts = []

    # --- overlays ---------------------------------------------------------
    def map_device(self, base, array, on_write=None):
        """Map a numpy array's bytes at ``base`` (buffered address)."""
        view = np.ascontiguousarray(array).view(np.uint8).reshape(-1)
        if not np.shares_memory(view, array):
            raise ValueError("device arrays must be contiguous")
        entry = (base, base + view.size, view, on_write)
        i = bisect.bisect(self._ov_starts, base)
        self._overlays.insert(i, entry)
        self._ov_starts.insert(i, base)

    def unmap_device(self, base):
        """Remove the overlay mapped at ``base``; returns its u8 view."""
        i = self._ov_starts.index(base)
        self._ov_starts.pop(i)
        return self._overlays.pop(i)[2]

    # --- pinned SDRAM (buffers a compiled kernel writes directly) -------------
    def pin(self, addr, n, into=None):
        """Hold SDRAM ``[addr, addr + n)`` as one contiguous u8 array (``into``, or a
        new one; mapped like a device, so every client access sees it) until
        :meth:`unpin`: a compiled kernel appends recordings to it with no Python in
        between. The range must be plain SDRAM, not overlapping another pinned range
        or device."""
        a = canonical(addr)
        segs = list(self._segments(a, n))
        if n <= 0 or len(segs) != 1 or segs[0][0] != "sdram":
            raise MemoryFault(f"0x{addr:08x}+{n} is not plain SDRAM (or is already pinned)")
        off = segs[0][2]
        arr = np.zeros(n, np.uint8) if into is None else into   # untouched pages: not resident
        first, last = off >> 12, (off + n - 1) >> 12
        for p in range(first, last + 1):
            page = self._pages.get(p)
            if page is None:
                continue
            lo, hi = max(off, p << 12), min(off + n, (p + 1) << 12)
            if isinstance(page, int):
                pat = np.frombuffer(page.to_bytes(4, "little") * (PAGE // 4), np.uint8)
            else:
                pat = np.frombuffer(page, np.uint8)
            arr[lo - off:hi - off] = pat[lo - (p << 12):hi - (p << 12)]
            if lo == p << 12 and hi == (p + 1) << 12:
                del self._pages[p]             # wholly under the pin: held by arr now
        self.map_device(a, arr)
        return arr

    def repin(self, addr, into):
        """Move a pinned range into the array ``into`` (same size; its bytes are
        taken as they are: the caller copied them)."""
        a = canonical(addr)
        i = self._ov_starts.index(a)
        base, end, view, hook = self._overlays[i]
        if into.size != view.size or into.dtype != np.uint8 or not into.flags.c_contiguous:
            raise ValueError("repin needs a contiguous u8 array of the pinned size")
        self._overlays[i] = (base, end, into, hook)

    def unpin(self, addr):
        """Put a pinned range's bytes back into the SDRAM pages."""
        a = canonical(addr)
        if a not in self._ov_starts:
            return
        view = self.unmap_device(a)
        self._sdram_write(a - SDRAM_BASE_BUF, view.tobytes())

    def _overlay_at(self, addr):
        i = bisect.bisect(self._ov_starts, addr) - 1
        if i >= 0:
            ov = self._overlays[i]
            if ov[0] <= addr < ov[1]:
                return ov, None
        nxt = self._ov_starts[i + 1] if i + 1 < len(self._ov_starts) else None
        return None, nxt

    # --- segment walk -------------------------------------------------------
    def _segments(self, addr, n):
        """Yield (kind, obj, offset, length) pieces covering [addr, addr+n)."""
        if n < 0 or addr < 0 or addr + n > 0x100000000:
            raise MemoryFault(f"access 0x{addr:08x}+{n} is outside the 32-bit space")
        a = canonical(addr)
        if canonical(addr + n - 1) - (n - 1) != a if n else False:
            raise MemoryFault(f"access 0x{addr:08x}+{n} crosses an alias boundary")
        end = a + n
        while a < end:
            ov, nxt = self._overlay_at(a)
            if ov is not None:
                ln = min(end, ov[1]) - a
                yield "dev", ov, a - ov[0], ln
                a += ln
                continue
            stop = end if nxt is None else min(end, nxt)
            if SDRAM_BASE_BUF <= a < SDRAM_BASE_BUF + SDRAM_SIZE:
                ln = min(stop, SDRAM_BASE_BUF + SDRAM_SIZE) - a
                yield "sdram", None, a - SDRAM_BASE_BUF, ln
            elif SYSRAM_BASE_BUF <= a < SYSRAM_BASE_BUF + SYSRAM_SIZE:
                ln = min(stop, SYSRAM_BASE_BUF + SYSRAM_SIZE) - a
                yield "sysram", None, a - SYSRAM_BASE_BUF, ln
            else:
                raise MemoryFault(f"no memory at 0x{a:08x}")
            a += ln

    def check(self, addr, n):
        """Raise MemoryFault unless [addr, addr+n) is all mapped."""
        for _ in self._segments(addr, n):
            pass

    # --- SDRAM pages --------------------------------------------------------
    def _sdram_read(self, off, n):
        out = bytearray()
        while n:
            p, o = off >> 12, off & _PAGE_MASK
            ln = min(n, PAGE - o)
            page = self._pages.get(p)
            if page is None:
                out += bytes(ln)
            elif isinstance(page, int):
                out += (page.to_bytes(4, "little") * (PAGE // 4))[o:o + ln]
            else:
                out += page[o:o + ln]
            off += ln
            n -= ln
        return bytes(out)

    def _page_for_write(self, p):
        page = self._pages.get(p)
        if page is None:
            page = self._pages[p] = bytearray(PAGE)
        elif isinstance(page, int):
            page = self._pages[p] = bytearray(page.to_bytes(4, "little") * (PAGE // 4))
        return page

    def _sdram_write(self, off, data):
        mv = memoryview(data)
        while len(mv):
            p, o = off >> 12, off & _PAGE_MASK
            ln = min(len(mv), PAGE - o)
            chunk = mv[:ln]
            if p not in self._pages and not any(chunk):
                pass                          # writing zeros to an untouched page
            else:
                self._page_for_write(p)[o:o + ln] = chunk
            off += ln
            mv = mv[ln:]

    def _sdram_fill(self, off, word, n):
        pat = word.to_bytes(4, "little")
        while n:
            p, o = off >> 12, off & _PAGE_MASK
            ln = min(n, PAGE - o)
            if o == 0 and ln == PAGE:
                if word == 0:
                    self._pages.pop(p, None)
                else:
                    self._pages[p] = word
            else:
                self._page_for_write(p)[o:o + ln] = pat * (ln // 4)
            off += ln
            n -= ln

    @property
    def resident_pages(self):
        return sum(1 for v in self._pages.values() if not isinstance(v, int))

    # --- public access --------------------------------------------------------
    def read(self, addr, n):
        out = []
        for kind, obj, off, ln in self._segments(addr, n):
            if kind == "sdram":
                out.append(self._sdram_read(off, ln))
            elif kind == "sysram":
                out.append(bytes(self.sysram[off:off + ln]))
            else:
                out.append(obj[2][off:off + ln].tobytes())
        return b"".join(out)

    def write(self, addr, data):
        segs = list(self._segments(addr, len(data)))   # fault before writing anything
        pos = 0
        for kind, obj, off, ln in segs:
            chunk = data[pos:pos + ln]
            if kind == "sdram":
                self._sdram_write(off, chunk)
            elif kind == "sysram":
                self.sysram[off:off + ln] = chunk
            else:
                obj[2][off:off + ln] = np.frombuffer(bytes(chunk), np.uint8)
                if obj[3] is not None:
                    obj[3](off, ln)
            pos += ln

    def fill(self, addr, word, n):
        """Fill n bytes (a whole number of words) with the 32-bit ``word``."""
        segs = list(self._segments(addr, n))
        for kind, obj, off, ln in segs:
            if kind == "sdram":
                self._sdram_fill(off, word, ln)
            else:
                pat = word.to_bytes(4, "little") * (ln // 4)
                if kind == "sysram":
                    self.sysram[off:off + ln] = pat
                else:
                    obj[2][off:off + ln] = np.frombuffer(pat, np.uint8)
                    if obj[3] is not None:
                        obj[3](off, ln)

    def read_word(self, addr):
        return int.from_bytes(self.read(addr, 4), "little")

    def write_word(self, addr, value):
        self.write(addr, (value & 0xFFFFFFFF).to_bytes(4, "little"))


class SarkHeap:
    """SARK's first-fit heap (``sark_alloc.c``: sark_heap_init / sark_xalloc /
    sark_xfree / sark_xfree_id / sark_heap_max), with its structures kept in
    the chip's memory so that clients walking it (spinnman ``get_heap``) see
    what they would on a chip.

    Layout: ``heap_t {free, first, last, free_bytes}`` at ``base``; blocks
    ``block_t {next, free}`` (8 bytes) precede each allocation. An allocated
    block's ``free`` field holds ``0xFFFF0000 + (app_id << 8) + tag``.
    """

    def __init__(self, mem, base, top, alloc_tag_base=None):
        self.mem = mem
        self.base = base
        self.first = base + 16
        self.last = top - 8
        self.alloc_tag_base = alloc_tag_base
        self.next = {self.first: self.last, self.last: None}   # block -> next block
        self.owner = {}                                         # allocated block -> entry
        self.free_list = [self.first]                           # address order
        self.free_bytes = self.last - self.first - 8
        self.tags = {}                                          # entry -> pointer
        self._write_block(self.first)
        self._write_block(self.last)
        self._write_header()

    # memory mirror
    def _write_header(self):
        free = self.free_list[0] if self.free_list else 0
        self.mem.write(self.base, b"".join((w & 0xFFFFFFFF).to_bytes(4, "little") for w in
                                           (free, self.first, self.last, self.free_bytes)))

    def _write_block(self, blk):
        nxt = self.next[blk] or 0
        if blk in self.owner:
            fr = 0xFFFF0000 + self.owner[blk]
        else:
            i = bisect.bisect_right(self.free_list, blk)
            fr = self.free_list[i] if (blk in self._free_set() and i < len(self.free_list)) else 0
        self.mem.write(blk, nxt.to_bytes(4, "little") + fr.to_bytes(4, "little"))

    def _free_set(self):
        return set(self.free_list)

    def _sync(self, *blocks):
        for b in blocks:
            if b is not None and b in self.next:
                self._write_block(b)
        for b in self.free_list:
            self._write_block(b)
        self._write_header()

    def _set_tag(self, entry, ptr):
        if self.alloc_tag_base is not None:
            self.mem.write_word(self.alloc_tag_base + 4 * entry, ptr)

    # SARK operations
    def alloc(self, size, app_id, tag=0, retry=False):
        """sark_xalloc: pointer to ``size`` bytes, or 0. With ``retry``
        (ALLOC_TAG_RETRY) an (app_id, tag) already allocated with exactly this
        usable size returns the existing block."""
        if size == 0 or tag > 255 or size > 0xFFFFFFFF:
            return 0
        entry = ((app_id & 0xFF) << 8) + tag
        if tag != 0 and entry in self.tags:
            old = self.tags[entry]
            return old if retry and self.block_size(old) == size else 0
        need = ((size + 3) & ~3) + 8
        for i, blk in enumerate(self.free_list):
            nxt = self.next[blk]
            new = blk + need
            if new > nxt:
                continue
            if new + 8 < nxt:                 # split, leaving no zero-size fragment
                self.next[new] = nxt
                self.next[blk] = new
                self.free_list[i] = new
            else:
                del self.free_list[i]
            self.free_bytes = (self.free_bytes - need) & 0xFFFFFFFF   # unsigned in SARK
            self.owner[blk] = entry
            ptr = blk + 8
            if tag != 0:
                self.tags[entry] = ptr
                self._set_tag(entry, ptr)
            self._sync(blk, self.next[blk])
            return ptr
        return 0

    def block_size(self, ptr):
        """Usable bytes of the allocated block at ``ptr`` (or None)."""
        blk = ptr - 8
        if blk not in self.owner:
            return None
        return self.next[blk] - blk - 8

    def holds(self, addr, n):
        """Do the ``n`` bytes at ``addr`` lie inside one allocated block?"""
        starts = sorted(self.owner)
        i = bisect.bisect_right(starts, addr - 8) - 1
        if i < 0:
            return False
        blk = starts[i]
        return blk + 8 <= addr and addr + n <= self.next[blk]

    def free(self, ptr):
        """sark_xfree; False if ``ptr`` is not an allocated block."""
        blk = ptr - 8
        entry = self.owner.pop(blk, None)
        if entry is None:
            return False
        if entry & 0xFF:
            self.tags.pop(entry, None)
            self._set_tag(entry, 0)
        self.free_bytes = (self.free_bytes + self.next[blk] - blk) & 0xFFFFFFFF
        bisect.insort(self.free_list, blk)
        i = self.free_list.index(blk)
        # merge with the following block if it is free
        if i + 1 < len(self.free_list) and self.next[blk] == self.free_list[i + 1]:
            nb = self.free_list.pop(i + 1)
            self.next[blk] = self.next.pop(nb)
        # merge into the preceding block if it is free and adjacent
        if i > 0 and self.next[self.free_list[i - 1]] == blk:
            pb = self.free_list[i - 1]
            self.next[pb] = self.next.pop(blk)
            del self.free_list[i]
        self._sync()
        return True

    def free_id(self, app_id):
        """sark_xfree_id: free every block of ``app_id``; returns the count."""
        blocks = [b for b, e in self.owner.items() if (e >> 8) & 0xFF == app_id]
        for b in sorted(blocks):
            self.free(b + 8)
        return len(blocks)

    def max_free(self):
        """sark_heap_max: the largest free block's usable bytes."""
        best = 0
        for blk in self.free_list:
            nxt = self.next[blk]
            if nxt is not None:
                best = max(best, nxt - blk - 8)
        return best

    def tag_ptr(self, app_id, tag):
        return self.tags.get(((app_id & 0xFF) << 8) + tag, 0)
