"""Minimise: make a chip's routing table fit its router.

``minimise(entries, target_length, protected=()) -> [RoutingEntry]``

Entries of one route are merged into covering entries (key = the common bits,
mask = the bits where they all agree) when the cover intersects no entry of a
different route and no ``protected`` key/mask (keys this chip must leave to
default routing). A group whose whole cover would intersect is split on the
highest bit where its keys differ and each half tried again, down to single
entries, which never intersect (the mapper's entries are disjoint). No two
entries of different routes overlap, so the order of the table does not matter
and every key an entry matched keeps its route. A cover also matches keys that
no entry matched; that is safe for keys nothing sends, and the keys that pass
through this chip by default routing are ``protected``. Not as tight as rig's
ordered covering (which uses the table's order as well); the tests compare them.
"""
from host_tools.mapping.routing import RoutingEntry


class TableTooLarge(ValueError):
    pass


def _cover(entries):
    """(key, mask) of the smallest entry matching every key of ``entries``: a bit
    is kept where every entry cares about it and all agree, else it is X."""
    mask = ones = zeros = 0xFFFFFFFF
    for e in entries:
        mask &= e.mask
        ones &= e.key                    # 1 in every entry
        zeros &= ~e.key                  # 0 in every entry
    keep = mask & (ones | zeros) & 0xFFFFFFFF
    return ones & keep, keep


def _intersects(key, mask, others):
    for k, m in others:
        if (key ^ k) & mask & m == 0:
            return True
    return False


def _merge(group, others, route):
    """Covers of ``group`` (entries of one route) that avoid ``others``."""
    if len(group) == 1:
        return list(group)
    key, mask = _cover(group)
    if not _intersects(key, mask, others):
        return [RoutingEntry(key, mask, route)]
    diff = 0
    for e in group:
        diff |= (e.key ^ group[0].key) & e.mask & group[0].mask
    if diff == 0:
        return list(group)
    bit = 1 << (diff.bit_length() - 1)
    lo = [e for e in group if not e.key & bit]
    hi = [e for e in group if e.key & bit]
    if not lo or not hi:
        return list(group)
    return _merge(lo, others, route) + _merge(hi, others, route)


def minimise(entries, target_length, protected=(), where=""):
    entries = list(entries)
    if len(entries) <= target_length:
        return entries
    by_route = {}
    for e in entries:
        by_route.setdefault(e.route, []).append(e)
    out = []
    for r, group in by_route.items():
        others = [(e.key, e.mask) for e in entries if e.route != r] + list(protected)
        out += _merge(sorted(group, key=lambda e: e.key), others, r)
    if len(out) > target_length:
        raise TableTooLarge(f"routing table{where} needs {len(out)} entries after "
                            f"minimisation (from {len(entries)}); the router has "
                            f"{target_length} free")
    return sorted(out, key=lambda e: (e.key, e.mask))
