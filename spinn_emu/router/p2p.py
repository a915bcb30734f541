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
from spinn_emu.protocol.structs import (P2P_MONITOR, P2P_NONE, p2p_entry,  # noqa: F401
                                        p2p_set_entry, p2p_word_index)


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
        w = p2p_word_index(x, y)
        table[w] = p2p_set_entry(table[w], y, code)
    return table


def p2p_lookup(table, x, y):
    return p2p_entry(table[p2p_word_index(x, y)], y)
