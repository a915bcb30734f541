"""Our routing-table minimiser (host_tools.mapping.minimise) against rig 2.4.1's
ordered covering on the same tables: both keep every key's route; ours is no
larger."""
import numpy as np
import pytest
from rig.routing_table import Routes, RoutingTableEntry
from rig.routing_table.ordered_covering import minimise as rig_ordered_covering

from host_tools.mapping.keys import KEY_MASK
from host_tools.mapping.minimise import minimise
from host_tools.mapping.routing import RoutingEntry


def to_rig(e):
    rs = {Routes(l) for l in range(6) if e.route >> l & 1}
    rs |= {Routes.core(p) for p in range(18) if e.route >> (6 + p) & 1}
    return RoutingTableEntry(rs, e.key, e.mask)


def rig_word(entry):
    w = 0
    for r in entry.route:
        w |= 1 << (r.core_num + 6 if r.is_core else int(r))
    return w


def first_match(table, key):
    return next((w for k, m, w in table if key & m == k), None)


@pytest.mark.parametrize("n_routes, n", [(3, 300), (10, 600), (2, 1000)])
def test_ours_keeps_every_route_and_is_no_larger_than_rigs(n_routes, n):
    rng = np.random.default_rng(n)
    table = [RoutingEntry((s + 1) << 12, KEY_MASK, 1 << (6 + int(rng.integers(n_routes))))
             for s in range(n)]
    ours = minimise(table, len(table) - 1)
    rigs = rig_ordered_covering([to_rig(e) for e in table], None)
    a = [(e.key, e.mask, e.route) for e in ours]
    b = [(e.key, e.mask, rig_word(e)) for e in rigs]
    for e in table:
        for key in (e.key, e.key | 0xFFF):
            assert first_match(a, key) == e.route == first_match(b, key)
    assert len(ours) <= len(rigs), (len(ours), len(rigs))
