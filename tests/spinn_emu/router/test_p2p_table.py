"""P2P routing table (protocols §7.3; chip-and-kernels §1.2-§1.3, §2.4)."""
import numpy as np
import pytest

from spinn_emu.machine import LINK_DELTAS, Machine
from spinn_emu.router.p2p import build_p2p_table, p2p_lookup, p2p_routes

# chip-and-kernels §1.3: the SpiNN-3 partial torus, link -> neighbour
SPINN3 = {
    (0, 0): {0: (1, 0), 1: (1, 1), 2: (0, 1), 5: (0, 1)},
    (0, 1): {0: (1, 1), 1: (1, 0), 2: (0, 0), 5: (0, 0)},
    (1, 0): {2: (1, 1), 3: (0, 0), 4: (0, 1), 5: (1, 1)},
    (1, 1): {2: (1, 0), 3: (0, 1), 4: (0, 0), 5: (1, 0)},
}
P2P_INIT = 0x00DB6DB6                   # every entry 6 ("none")


def spec_links():
    return {c: tuple(sorted(ls)) for c, ls in SPINN3.items()}


def spec_dest(chip, link):
    return SPINN3[chip][link]


def table_for(me):
    return build_p2p_table(p2p_routes(me, spec_links(), spec_dest))


def entry(table, x, y):
    """Column x starts at x * 128 bytes; y's 3 bits are at 3 * (y % 8) of word y // 8."""
    return (int(table[x * 32 + y // 8]) >> (3 * (y % 8))) & 7


def test_emulator_topology_is_the_spec_one():
    m = Machine.spinn3()
    assert {c: tuple(sorted(ls)) for c, ls in m.links.items()} == spec_links()
    for chip, links in SPINN3.items():
        for link in range(6):
            assert m.neighbour(chip, link) == links.get(link)


def test_a_mesh_line_has_no_wrap_around():
    m = Machine.mesh(3, 1)
    assert m.chips == ((0, 0), (1, 0), (2, 0))
    assert m.links == {(0, 0): (0,), (1, 0): (0, 3), (2, 0): (3,)}
    assert m.neighbour((0, 0), 3) is None and m.neighbour((2, 0), 0) is None
    r = p2p_routes((0, 0), m.links, m.neighbour)
    assert r == {(0, 0): 7, (1, 0): 0, (2, 0): 0}


def test_columns_seen_from_00():
    t = table_for((0, 0))
    assert len(t) == 8192
    assert t.dtype == np.uint32
    assert int(t[0]) == 0x00DB6D97          # (0,0) = 7, (0,1) = 2 (N)
    assert int(t[32]) == 0x00DB6D88         # (1,0) = 0 (E), (1,1) = 1 (NE)


@pytest.mark.parametrize("me", sorted(SPINN3))
def test_every_chip_routes_to_every_other_in_one_hop(me):
    t = table_for(me)
    for dest in SPINN3:
        code = entry(t, *dest)
        assert code == p2p_lookup(t, *dest)
        if dest == me:
            assert code == 7
        else:
            assert code in SPINN3[me], (me, dest, code)
            assert SPINN3[me][code] == dest
    # nothing else is reachable: every other word is untouched
    expect = np.full(8192, P2P_INIT, np.uint32)
    expect[[0, 32]] = t[[0, 32]]
    assert np.array_equal(t, expect)
    assert entry(t, 2, 0) == entry(t, 0, 2) == entry(t, 255, 255) == 6


def test_routes_follow_shortest_paths():
    # a line (0,0) -E- (1,0) -E- (2,0) -E- (3,0): every route from (0,0) leaves east
    links = {(0, 0): (0,), (1, 0): (0, 3), (2, 0): (0, 3), (3, 0): (3,)}

    def dest(c, l):
        dx, dy = LINK_DELTAS[l]
        return c[0] + dx, c[1] + dy
    r = p2p_routes((0, 0), links, dest)
    assert r == {(0, 0): 7, (1, 0): 0, (2, 0): 0, (3, 0): 0}
    r = p2p_routes((2, 0), links, dest)
    assert r == {(2, 0): 7, (3, 0): 0, (1, 0): 3, (0, 0): 3}
