"""The board route of a tick's packets (spinn_emu.router.mc.mc_route_chips) and the
order a chip's cores take them in (mc_chip_order), without a board: the rules of each
router (table, default routing of link arrivals, dropping of unmatched local
packets), the counters of each hop, the hop bound and the buffers' growth."""
import numpy as np

from spinn_emu.machine import Machine
from spinn_emu.router.diagnostics import DUMP_MC, EXT_MC, LOC_MC
from spinn_emu.router.mc import FLAG_SHIFT, MAX_BOARD_HOPS, mc_chip_order, mc_route_chips

CORE = lambda p: 1 << (6 + p)       # noqa: E731 (route bit of core p)


def tables(machine, entries):
    """entries: chip index -> [(key, mask, route)] -> (offsets, keys, masks, routes)."""
    off = [0]
    k, m, r = [], [], []
    for c in range(machine.n_chips):
        for key, mask, route in entries.get(c, ()):
            k.append(key)
            m.append(mask)
            r.append(route)
        off.append(len(k))
    u = lambda a: np.array(a, np.uint32)     # noqa: E731
    return np.array(off, np.int64), u(k), u(m), u(r)


def route(machine, entries, sent, max_hops=MAX_BOARD_HOPS):
    """sent: [(source chip index, [keys])] -> rows, blocks, counts."""
    keys = np.array([k for _, ks in sent for k in ks], np.uint32)
    seg = np.cumsum([0] + [len(ks) for _, ks in sent]).astype(np.int64)
    src = np.array([c for c, _ in sent], np.int64)
    nb = np.array(machine.neighbour_table(), np.int64).reshape(machine.n_chips, 6)
    return mc_route_chips(keys, np.arange(len(keys), dtype=np.uint32),
                          np.ones(len(keys), np.uint8), seg, src, nb,
                          *tables(machine, entries), max_hops)


def link_to(machine, a, b):
    nb = np.array(machine.neighbour_table()).reshape(machine.n_chips, 6)
    return int(np.flatnonzero(nb[a] == b)[0])


def test_two_hops_on_a_line_with_default_routing_in_between():
    m = Machine.named("mesh:3x1")
    east = link_to(m, 0, 1)
    assert link_to(m, 1, 2) == east
    # chip 0 sends key 0x100 east; chip 1 has no entry (straight on); chip 2 takes it
    rows, blocks, counts = route(m, {0: [(0x100, 0xFF00, 1 << east)],
                                     2: [(0x100, 0xFF00, CORE(3))]}, [(0, [0x100, 0x101])])
    assert blocks.tolist() == [[0, 2, 0, 2]]
    assert [r[1] for r in rows] == [0x100, 0x101]
    assert all((r[3] & 0x3FFFF) == 1 << 3 and (r[3] >> FLAG_SHIFT) & 1 for r in rows)
    assert all(r[0] >> 59 == 2 for r in rows), "two hops"
    assert counts[0, LOC_MC] == 2 and counts[1, EXT_MC] == 2 and counts[2, EXT_MC] == 2
    assert counts[:, DUMP_MC].sum() == 0


def test_unmatched_local_packets_are_dropped_at_their_chip():
    m = Machine.named("mesh:3x1")
    rows, blocks, counts = route(m, {0: [(0x100, 0xFF00, CORE(1))]}, [(0, [0x100, 0x200])])
    assert blocks.tolist() == [[0, 0, 0, 1]] and rows[0][1] == 0x100
    assert counts[0, LOC_MC] == 1 and counts[0, DUMP_MC] == 1


def test_a_routing_loop_ends_after_max_hops_and_the_buffers_grow():
    m = Machine.named("mesh:2x1")
    e = link_to(m, 0, 1)
    w = link_to(m, 1, 0)
    # ping-pong with a core at each end: every hop delivers, far beyond the first buffers
    n = 40
    rows, blocks, counts = route(m, {0: [(0x100, 0xFF00, (1 << e) | CORE(1))],
                                     1: [(0x100, 0xFF00, (1 << w) | CORE(2))]},
                                 [(0, [0x100] * n)], max_hops=12)
    assert len(rows) == n * 13
    assert counts[0, LOC_MC] == n and counts[0, EXT_MC] + counts[1, EXT_MC] == n * 12


def test_each_chip_takes_its_own_packets_first_then_by_hops_and_arrival_link():
    m = Machine.named("spinn3")
    entries = {c: [(0x100 * (s + 1), 0xFF00, CORE(1) | sum(1 << link_to(m, s, d)
                                                              for d in range(4) if d != s))
                   if c == s else (0x100 * (s + 1), 0xFF00, CORE(1))
                   for s in range(4)] for c in range(4)}
    sent = [(s, [0x100 * (s + 1) + i for i in range(3)]) for s in (3, 1, 0, 2)]
    rows, blocks, counts = route(m, entries, sent)
    for chip in range(4):
        sel = np.zeros(len(blocks) + 1, np.int64)
        ok = np.zeros(len(rows) + 1, np.int64)
        idx = np.zeros(len(rows) + 1, np.int64)
        n = mc_chip_order(rows, blocks, chip, sel, ok, idx)
        got = [int(rows[i, 1]) >> 8 for i in idx[:n]]
        others = [s + 1 for s in range(4) if s != chip]
        assert got[:3] == [chip + 1] * 3, (chip, got)         # its own first (hop 0)
        assert sorted(got[3:]) == sorted(others * 3)
        links = [int(rows[i, 0] >> 23) & 7 for i in idx[3:n]]
        assert links == sorted(links), "then by the link they arrived on"
        assert counts[chip, LOC_MC] == 3


def _stable_order(rows, blocks, chip):
    """mc_chip_order's order by its definition: the chip's blocks own chip first, then
    by source, their rows concatenated and sorted stably by the order key."""
    sel = sorted((j for j in range(len(blocks)) if blocks[j, 1] == chip),
                 key=lambda j: (-1 if blocks[j, 0] == chip else blocks[j, 0]))
    cat = [r for j in sel for r in range(blocks[j, 2], blocks[j, 3])]
    return sorted(cat, key=lambda r: rows[r, 0])            # (sorted() is stable)


def test_chip_order_merges_ordered_blocks_and_sorts_the_rest_as_a_stable_sort():
    """Blocks in order are merged (the earlier block first on equal keys), others and
    more than MERGE_MAX_BLOCKS blocks sorted: the same order either way."""
    from spinn_emu.router.mc import MERGE_MAX_BLOCKS
    rng = np.random.default_rng(3)
    for trial in range(300):
        n_src = int(rng.integers(1, MERGE_MAX_BLOCKS + 4))
        chip = int(rng.integers(0, n_src))
        rows, blocks = [], []
        for s in rng.permutation(n_src):
            for dest in (chip, (chip + 1) % (n_src + 1)):
                m = int(rng.integers(1, 12))
                # few distinct keys: ties within and across blocks
                keys = rng.integers(0, 6, m) << 59 | rng.integers(0, 3, m) << 23
                if trial % 2:
                    keys = np.sort(keys, kind="stable")            # the merge path
                blocks.append([s, dest, len(rows), len(rows) + m])
                rows += [[k, 0, 0, 0] for k in keys.tolist()]
        rows, blocks = np.array(rows, np.int64), np.array(blocks, np.int64)
        sel = np.zeros(len(blocks) + 1, np.int64)
        ok = np.zeros(len(rows) + 1, np.int64)
        idx = np.zeros(len(rows) + 1, np.int64)
        n = mc_chip_order(rows, blocks, chip, sel, ok, idx)
        assert idx[:n].tolist() == _stable_order(rows, blocks, chip), trial
