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
