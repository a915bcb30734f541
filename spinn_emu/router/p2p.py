"""The P2P routing table (protocols §7.3, chip-and-kernels §2.4).

65,536 three-bit entries, eight per word; destination (x, y) lives in word
``x * 32 + y // 8`` at bits ``3 * (y % 8)``. Codes 0-5 are links, 6 is
"none" and 7 is "this chip". SC&MP fills it with shortest-hop routes found
by P2PB flooding; we compute the same by breadth-first search over the
working links, preferring the lowest link number on ties (which gives the
column words 0x00DB6D97 / 0x00DB6D88 for (0,0) on a SpiNN-3).
"""
from collections import deque

import numpy as np

from spinn_emu.consts import P2P_INIT, P2P_TABLE_WORDS

P2P_NONE = 6
P2P_MONITOR = 7


def p2p_routes(me, links, link_dest):
    """{dest chip: first link} for every chip reachable from ``me``.

    ``links``: {chip: iterable of working link ids}; ``link_dest(chip, l)``
    gives the neighbour (None: no chip there).
    """
    first = {me: P2P_MONITOR}
    queue = deque()
    for l in sorted(links[me]):
        n = link_dest(me, l)
        if n is not None and n not in first:
            first[n] = l
            queue.append(n)
    while queue:
        c = queue.popleft()
        for l in sorted(links.get(c, ())):
            n = link_dest(c, l)
            if n is not None and n not in first:
                first[n] = first[c]
                queue.append(n)
    return first


def build_p2p_table(routes):
    """The 8192-word table with ``routes`` ({(x, y): code}) written in."""
    table = np.full(P2P_TABLE_WORDS, P2P_INIT, np.uint32)
    for (x, y), code in routes.items():
        w = x * 32 + y // 8
        sh = 3 * (y % 8)
        table[w] = (int(table[w]) & ~(7 << sh)) | (code << sh)
    return table


def p2p_lookup(table, x, y):
    w = int(table[x * 32 + y // 8])
    return (w >> (3 * (y % 8))) & 7
