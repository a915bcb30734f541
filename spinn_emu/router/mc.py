"""Multicast routing, batched in numba (chip-and-kernels §2.2-§2.3, §2.7).

A packet with key K takes the route of the lowest-index entry with
``(K & mask) == key``. One that matches nothing is default-routed straight
through (out on the link opposite its arrival link) if it came from a link,
and dropped (DUMP_MC) if it came from a local core. Counters: LOC_MC / EXT_MC
count routed packets by source, DUMP_MC the dropped ones.

The table is searched over a compacted copy of its valid entries (in index
order, so "lowest index wins" is kept); entries whose key has a bit set
outside the mask can never match and are left out.
"""
import numpy as np
from numba import njit

from spinn_emu.router.diagnostics import DUMP_MC, EXT_MC, LOC_MC

LOCAL = -1          # source link of a packet sent by a core on this chip


@njit(cache=True)
def mc_route(keys, src_link, tab_key, tab_mask, tab_route, counters, out_route):
    """Route ``keys[i]`` (arrived on ``src_link[i]``, or LOCAL); write the
    24-bit route word (links 0-5, cores in bits 6-23) into ``out_route[i]``,
    0 for a dropped packet. Updates ``counters`` (the router's diagnostic
    registers). Allocation-free."""
    n_tab = tab_key.shape[0]
    for i in range(keys.shape[0]):
        k = keys[i]
        r = np.int64(-1)
        for e in range(n_tab):
            if (k & tab_mask[e]) == tab_key[e]:
                r = np.int64(tab_route[e])
                break
        link = src_link[i]
        if r < 0:
            if link < 0:
                counters[DUMP_MC] += 1
                out_route[i] = 0
            else:
                counters[EXT_MC] += 1
                out_route[i] = np.uint32(1) << np.uint32((link + 3) % 6)
        else:
            if link < 0:
                counters[LOC_MC] += 1
            else:
                counters[EXT_MC] += 1
            out_route[i] = np.uint32(r)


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
_FLAG_SHIFT = 24                # record column 3: cores | has_payload << 24


@njit(cache=True)
def _lookup(k, tab_key, tab_mask, tab_route, a, b):
    for e in range(a, b):
        if (k & tab_mask[e]) == tab_key[e]:
            return np.int64(tab_route[e])
    return np.int64(-1)


@njit(cache=True)
def _grow(a, n):
    b = np.empty((2 * a.shape[0] + 16,) + a.shape[1:], a.dtype)
    b[:n] = a[:n]
    return b


@njit(cache=True)
def mc_board_route(keys, payloads, flags, me, nb, tab_off, tab_key, tab_mask, tab_route,
                   counters, deltas, max_hops):
    """Route the packets the cores of chip ``me`` sent this tick across the whole board.

    ``nb[c, l]`` is the chip link ``l`` of chip ``c`` reaches (-1: no link, or a dead
    chip); chip ``c``'s compacted table is entries ``tab_off[c]:tab_off[c + 1]`` of
    ``tab_key / tab_mask / tab_route``. Each hop is routed as :func:`mc_route` routes it
    (the table of the chip the packet is on, default routing of unmatched link arrivals,
    dropping of unmatched local packets); ``counters`` (chip ``me``'s registers) and
    ``deltas[c]`` (the EXT_MC increments of every other chip ``c``; only a packet's own
    chip sees it as local or drops it) count each hop where it happens.

    Returns ``(rec, start)``: one delivery per (chip reached, packet, path), grouped by
    chip (chip c's are ``rec[start[c]:start[c + 1]]``), each row ``(order, key, payload,
    cores | has_payload << 24)``. ``order`` sorts a chip's deliveries into the order in
    which hop-by-hop routing would hand them to its cores: first by hops, then by the
    arrival links of the path (the last hop's most significant, lowest link first), then
    by the packet's index among those its chip sent."""
    n = keys.shape[0]
    n_chips = nb.shape[0]
    d = np.empty((n + 16, 5), np.int64)          # chip, order, packet, cores, (spare)
    nd = 0
    f = np.empty((2 * n + 16, 3), np.int64)      # chip, arrival link, packet
    fc = np.empty(2 * n + 16, np.int64)          # arrival links so far (order key digits)
    nf = 0
    a0 = tab_off[me]
    b0 = tab_off[me + 1]
    for i in range(n):
        r = _lookup(keys[i], tab_key, tab_mask, tab_route, a0, b0)
        if r < 0:
            counters[DUMP_MC] += 1
            continue
        counters[LOC_MC] += 1
        cores = (r >> 6) & _CORES
        if cores:
            if nd == d.shape[0]:
                d = _grow(d, nd)
            d[nd, 0] = me
            d[nd, 1] = i
            d[nd, 2] = i
            d[nd, 3] = cores
            nd += 1
        for l in range(6):
            if (r >> l) & 1:
                c = nb[me, l]
                if c >= 0:
                    if nf == f.shape[0]:
                        f = _grow(f, nf)
                        fc = _grow(fc, nf)
                    a = (l + 3) % 6
                    f[nf, 0] = c
                    f[nf, 1] = a
                    f[nf, 2] = i
                    fc[nf] = a
                    nf += 1
    hops = 1
    while nf > 0:
        g = np.empty((2 * nf + 16, 3), np.int64)
        gc = np.empty(2 * nf + 16, np.int64)
        ng = 0
        for j in range(nf):
            c = f[j, 0]
            a = f[j, 1]
            i = f[j, 2]
            code = fc[j]
            if c == me:
                counters[EXT_MC] += 1
            else:
                deltas[c] += 1
            r = _lookup(keys[i], tab_key, tab_mask, tab_route, tab_off[c], tab_off[c + 1])
            if r < 0:
                r = np.int64(1) << ((a + 3) % 6)            # default routing: straight on
            cores = (r >> 6) & _CORES
            if cores:
                if nd == d.shape[0]:
                    d = _grow(d, nd)
                d[nd, 0] = c
                d[nd, 1] = (np.int64(hops) << 59) | (code << _I_BITS) | i
                d[nd, 2] = i
                d[nd, 3] = cores
                nd += 1
            if hops < max_hops:
                for l in range(6):
                    if (r >> l) & 1:
                        c2 = nb[c, l]
                        if c2 >= 0:
                            if ng == g.shape[0]:
                                g = _grow(g, ng)
                                gc = _grow(gc, ng)
                            a2 = (l + 3) % 6
                            g[ng, 0] = c2
                            g[ng, 1] = a2
                            g[ng, 2] = i
                            gc[ng] = code | (np.int64(a2) << (3 * hops))
                            ng += 1
        f = g
        fc = gc
        nf = ng
        hops += 1
    # group by chip (counting sort, stable)
    start = np.zeros(n_chips + 1, np.int64)
    for j in range(nd):
        start[d[j, 0] + 1] += 1
    for c in range(n_chips):
        start[c + 1] += start[c]
    pos = start[:n_chips].copy()
    rec = np.empty((nd, 4), np.int64)
    for j in range(nd):
        c = d[j, 0]
        i = d[j, 2]
        q = pos[c]
        pos[c] += 1
        rec[q, 0] = d[j, 1]
        rec[q, 1] = keys[i]
        rec[q, 2] = payloads[i]
        rec[q, 3] = d[j, 3] | (np.int64(flags[i] != 0) << _FLAG_SHIFT)
    return rec, start


@njit(cache=True)
def mc_group_deliveries(rec, n_cores):
    """One chip's deliveries of a tick (rows of :func:`mc_board_route`, from any number of
    source chips, concatenated) -> ``(keys, payloads, has_payload, start)``: core p's
    packets are ``[start[p]:start[p + 1]]``, in ``order``."""
    n = rec.shape[0]
    order = np.argsort(rec[:, 0].copy())
    start = np.zeros(n_cores + 1, np.int64)
    for j in range(n):
        cores = rec[j, 3] & _CORES
        for p in range(n_cores):
            if (cores >> p) & 1:
                start[p + 1] += 1
    for p in range(n_cores):
        start[p + 1] += start[p]
    pos = start[:n_cores].copy()
    total = start[n_cores]
    ok = np.empty(total, np.uint32)
    op = np.empty(total, np.uint32)
    of = np.empty(total, np.uint8)
    for jj in range(n):
        j = order[jj]
        cores = rec[j, 3] & _CORES
        for p in range(n_cores):
            if (cores >> p) & 1:
                q = pos[p]
                pos[p] += 1
                ok[q] = np.uint32(rec[j, 1])
                op[q] = np.uint32(rec[j, 2])
                of[q] = np.uint8((rec[j, 3] >> _FLAG_SHIFT) & 1)
    return ok, op, of, start
