"""Multicast routing, batched in numba (chip-and-kernels §2.2-§2.3, §2.7).

A packet with key K takes the route of the lowest-index entry with
``(K & mask) == key``. One that matches nothing is default-routed straight
through (out on the link opposite its arrival link) if it came from a link,
and dropped (DUMP_MC) if it came from a local core. Counters: LOC_MC / EXT_MC
count routed packets by source, DUMP_MC the dropped ones.

:func:`mc_route_chips` follows every packet a worker's chips sent in a tick over
the whole board, as many hops as it takes, in one call; :func:`mc_chip_order`
puts a chip's deliveries in the order its cores take them. The table is
searched over a compacted copy of its valid entries (in index order, so
"lowest index wins" is kept); entries whose key has a bit set outside the mask
can never match and are left out.
"""
import numpy as np
from numba import njit

from spinn_emu.router.diagnostics import DUMP_MC, EXT_MC, LOC_MC



def compact_table(key, mask, route):
    """(key, mask, route) arrays of the entries that can match, in index order."""
    valid = (key & ~mask) == 0
    return (np.ascontiguousarray(key[valid]), np.ascontiguousarray(mask[valid]),
            np.ascontiguousarray(route[valid]))


# --- the whole board's route of a chip's packets (the tick engine) -------------------

#: link traversals a packet may make within one tick; a packet still travelling
#: after this many hops (only possible in a routing loop) is lost
MAX_BOARD_HOPS = 12
_I_BITS = 23                    # order key: hops << 59 | arrival links << 23 | packet index
_CORES = 0x3FFFF                # route bits 6..23: cores 0..17
FLAG_SHIFT = 24                # record column 3: cores | has_payload << 24


@njit(cache=True)
def _route_all(keys, payloads, flags, seg, src_chips, nb, tab_off, tab_key, tab_mask,
               tab_route, max_hops, counts, dl, fr, rows, blocks, per_chip, used):
    """The body of :func:`mc_route_chips`, into buffers it is given (no array is
    rebound in the loops: numba would then count references at every access).
    ``dl`` rows: one source's deliveries (chip, order, packet, cores); ``fr[h & 1]``:
    the frontier at hop h (chip, arrival link, packet, arrival links so far).
    Returns False if a buffer was too small (nothing is then valid)."""
    n_chips = nb.shape[0]
    cap_d = dl.shape[0]
    cap_f = fr.shape[1]
    n_rows = 0
    n_blocks = 0
    for s in range(src_chips.shape[0]):
        a0 = seg[s]
        b0 = seg[s + 1]
        if b0 <= a0:
            continue
        me = src_chips[s]
        nd = 0
        nf = 0
        for i in range(b0 - a0):
            k = np.int64(keys[a0 + i])
            r = np.int64(-1)
            for e in range(tab_off[me], tab_off[me + 1]):
                if (k & tab_mask[e]) == tab_key[e]:
                    r = np.int64(tab_route[e])
                    break
            if r < 0:
                counts[me, DUMP_MC] += 1
                continue
            counts[me, LOC_MC] += 1
            cores = (r >> 6) & _CORES
            if cores:
                if nd == cap_d:
                    return False
                dl[nd, 0] = me
                dl[nd, 1] = i
                dl[nd, 2] = i
                dl[nd, 3] = cores
                nd += 1
            for l in range(6):
                if (r >> l) & 1:
                    c = nb[me, l]
                    if c >= 0:
                        if nf == cap_f:
                            return False
                        a = (l + 3) % 6
                        fr[0, nf, 0] = c
                        fr[0, nf, 1] = a
                        fr[0, nf, 2] = i
                        fr[0, nf, 3] = a
                        nf += 1
        hops = 1
        while nf > 0:
            cur = (hops - 1) & 1
            nxt = hops & 1
            ng = 0
            for j in range(nf):
                c = fr[cur, j, 0]
                a = fr[cur, j, 1]
                i = fr[cur, j, 2]
                code = fr[cur, j, 3]
                counts[c, EXT_MC] += 1
                k = np.int64(keys[a0 + i])
                r = np.int64(-1)
                for e in range(tab_off[c], tab_off[c + 1]):
                    if (k & tab_mask[e]) == tab_key[e]:
                        r = np.int64(tab_route[e])
                        break
                if r < 0:
                    r = np.int64(1) << ((a + 3) % 6)            # default routing: straight on
                cores = (r >> 6) & _CORES
                if cores:
                    if nd == cap_d:
                        return False
                    dl[nd, 0] = c
                    dl[nd, 1] = (np.int64(hops) << 59) | (code << _I_BITS) | i
                    dl[nd, 2] = i
                    dl[nd, 3] = cores
                    nd += 1
                if hops < max_hops:
                    for l in range(6):
                        if (r >> l) & 1:
                            c2 = nb[c, l]
                            if c2 >= 0:
                                if ng == cap_f:
                                    return False
                                a2 = (l + 3) % 6
                                fr[nxt, ng, 0] = c2
                                fr[nxt, ng, 1] = a2
                                fr[nxt, ng, 2] = i
                                fr[nxt, ng, 3] = code | (np.int64(a2) << (3 * hops))
                                ng += 1
            nf = ng
            hops += 1
        # this source's deliveries grouped by chip (counting sort, stable)
        if n_rows + nd > rows.shape[0]:
            return False
        per_chip[:] = 0
        for j in range(nd):
            per_chip[dl[j, 0] + 1] += 1
        for c in range(n_chips):
            if per_chip[c + 1]:
                blocks[n_blocks, 0] = me
                blocks[n_blocks, 1] = c
                blocks[n_blocks, 2] = n_rows + per_chip[c]
                blocks[n_blocks, 3] = n_rows + per_chip[c] + per_chip[c + 1]
                n_blocks += 1
            per_chip[c + 1] += per_chip[c]
        for j in range(nd):
            c = dl[j, 0]
            q = n_rows + per_chip[c]
            per_chip[c] += 1
            i = dl[j, 2]
            rows[q, 0] = dl[j, 1]
            rows[q, 1] = keys[a0 + i]
            rows[q, 2] = payloads[a0 + i]
            rows[q, 3] = dl[j, 3] | (np.int64(flags[a0 + i] != 0) << FLAG_SHIFT)
        n_rows += nd
    used[0] = n_rows
    used[1] = n_blocks
    return True


@njit(cache=True)
def mc_route_chips(keys, payloads, flags, seg, src_chips, nb, tab_off, tab_key, tab_mask,
                   tab_route, max_hops):
    """The board route of every packet a worker's chips sent in one tick: chip
    ``src_chips[s]`` sent ``keys[seg[s]:seg[s + 1]]`` (with their payloads / flags).
    Each packet is followed hop by hop with the rule each router applies: the table
    of the chip the packet is on, default routing of unmatched link arrivals,
    dropping of unmatched local packets; ``nb[c, l]`` is the chip link ``l`` of chip
    ``c`` reaches (-1: no link, or a dead chip), chip ``c``'s compacted table is
    entries ``tab_off[c]:tab_off[c + 1]``. A packet still travelling after
    ``max_hops`` hops (a routing loop) is lost.

    Returns ``(rows, blocks, counts)``: the deliveries of each (source chip,
    destination chip) pair are ``rows[a:b]`` for a row ``(src, dest, a, b)`` of
    ``blocks`` (sources in the order given, destinations ascending), each row
    ``(order, key, payload, cores | has_payload << 24)``; ``order`` sorts a chip's
    deliveries from one source into the order in which hop-by-hop routing would hand
    them to its cores: first by hops, then by the arrival links of the path (the last
    hop's most significant, lowest link first), then by the packet's index among those
    its chip sent. ``counts[c, i]`` is what this tick adds to chip ``c``'s diagnostic
    counter ``i`` (LOC_MC / DUMP_MC of the sources, EXT_MC of every chip a packet
    crossed)."""
    n_chips = nb.shape[0]
    n = keys.shape[0]
    cap = n_chips * n + 64            # one delivery per chip per packet: enough unless
    while True:                       # routes fork back onto chips already reached
        counts = np.zeros((n_chips, 16), np.int64)
        dl = np.empty((cap, 4), np.int64)
        fr = np.empty((2, 6 * cap, 4), np.int64)
        rows = np.empty((cap, 4), np.int64)
        blocks = np.empty((n_chips * src_chips.shape[0] + 1, 4), np.int64)
        per_chip = np.zeros(n_chips + 1, np.int64)
        used = np.zeros(2, np.int64)
        if _route_all(keys, payloads, flags, seg, src_chips, nb, tab_off, tab_key, tab_mask,
                      tab_route, max_hops, counts, dl, fr, rows, blocks, per_chip, used):
            return rows[:used[0]], blocks[:used[1]], counts
        cap *= 4


@njit(cache=True)
def mc_gather_blocks(rows, blocks, sel):
    """The blocks ``blocks[sel]`` with their rows made contiguous, in that order ->
    ``(rows, blocks)`` (what one tick message to another worker carries)."""
    n = 0
    for j in sel:
        n += blocks[j, 3] - blocks[j, 2]
    out = np.empty((n, 4), np.int64)
    ob = np.empty((sel.shape[0], 4), np.int64)
    r = 0
    for i in range(sel.shape[0]):
        j = sel[i]
        a, b = blocks[j, 2], blocks[j, 3]
        ob[i, 0] = blocks[j, 0]
        ob[i, 1] = blocks[j, 1]
        ob[i, 2] = r
        for q in range(a, b):
            for x in range(4):
                out[r, x] = rows[q, x]
            r += 1
        ob[i, 3] = r
    return out, ob


#: a chip's deliveries come from at most this many blocks (source chips) for the
#: merge in :func:`mc_chip_order`; more go through a sort
MERGE_MAX_BLOCKS = 8


@njit(cache=True)
def mc_chip_order(rows, blocks, chip, sel, order_keys, ridx):
    """Chip ``chip``'s deliveries in the order hop-by-hop routing hands them over:
    its blocks arranged own chip first, then by source chip, their rows sorted
    (stably) by the routing order key. Fills ``ridx[:n]`` with row indices; returns n.
    ``sel``, ``order_keys``: scratch of sufficient size.

    Each block's rows usually are in order already (one path from each source): then
    the blocks are merged (the earlier block first on equal keys: what the stable
    sort gives), else sorted."""
    nsel = 0
    for j in range(blocks.shape[0]):
        if blocks[j, 1] == chip:
            # insertion by (source != chip, source): own chip first
            key = -1 if blocks[j, 0] == chip else blocks[j, 0]
            q = nsel
            while q > 0:
                o = sel[q - 1]
                ko = -1 if blocks[o, 0] == chip else blocks[o, 0]
                if ko <= key:
                    break
                sel[q] = o
                q -= 1
            sel[q] = j
            nsel += 1
    n = 0
    in_order = nsel <= MERGE_MAX_BLOCKS
    for i in range(nsel):
        j = sel[i]
        a, b = blocks[j, 2], blocks[j, 3]
        n += b - a
        for r in range(a + 1, b):
            if rows[r, 0] < rows[r - 1, 0]:
                in_order = False
    if in_order:
        # merge: order_keys[i] is block i's next row
        for i in range(nsel):
            order_keys[i] = blocks[sel[i], 2]
        for out in range(n):
            best = -1
            bk = np.int64(0)
            for i in range(nsel):
                r = order_keys[i]
                if r < blocks[sel[i], 3] and (best < 0 or rows[r, 0] < bk):
                    best = i
                    bk = rows[r, 0]
            ridx[out] = order_keys[best]
            order_keys[best] += 1
        return n
    n = 0
    for i in range(nsel):
        j = sel[i]
        for r in range(blocks[j, 2], blocks[j, 3]):
            order_keys[n] = rows[r, 0]
            ridx[n] = r
            n += 1
    perm = np.argsort(order_keys[:n], kind="mergesort")
    for i in range(n):
        sel_r = ridx[perm[i]]
        order_keys[i] = sel_r
    for i in range(n):
        ridx[i] = order_keys[i]
    return n
