"""Minimise: make a chip's routing table fit its router.

``minimise(entries, target_length, protected=()) -> [RoutingEntry]``

An ordered covering (after Mundy et al. 2016, as rig's): the entries are grouped
by route, the groups ordered smallest first, and each group's entries merged
into covering entries (key = the bits they all share, the rest X). The router
takes the first match (chip-and-kernels §4), so a cover may span the keys of
groups placed before it, but never a key of a group placed after it, nor a
``protected`` key/mask (keys that reach this chip and must find no entry: those
passed on by default routing and those nothing routes, which are dropped). A
group whose whole cover would capture such a key is split on the highest bit
where its keys differ and each half tried again, down to the original entries,
which never overlap (the mapper's key blocks are disjoint). Every key an entry
matched keeps its route; keys no entry matched and nothing sends may now match
one. The tests compare the result with rig's ``minimise``.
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
    # smallest groups first, the largest last (its cover may then span the others)
    groups = sorted(by_route.items(), key=lambda kv: (len(kv[1]), kv[0]))
    out = []
    for g, (r, group) in enumerate(groups):
        later = [(e.key, e.mask) for _, grp in groups[g + 1:] for e in grp]
        covers = _merge(sorted(group, key=lambda e: e.key), later + list(protected), r)
        out += sorted(covers, key=lambda e: (e.key, e.mask))
    if len(out) > target_length:
        raise TableTooLarge(f"routing table{where} needs {len(out)} entries after "
                            f"minimisation (from {len(entries)}); the router has "
                            f"{target_length} free")
    return out
