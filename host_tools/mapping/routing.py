"""Routing: a multicast tree per source slice over the machine's working links,
and the routing entries it needs on each chip.

``route(nets, machine) -> {chip: [RoutingEntry]}``: ``nets`` are
:class:`Net` values (key, mask, source chip, target (chip, core) set). Each tree
is the union of shortest paths (breadth-first over working links, links tried
0..5, so trees are deterministic) from the source chip to each target chip; a
chip of the tree gets the entry ``key/mask -> child links | target cores``.
An entry is dropped when default routing does the same (chip-and-kernels §4:
a packet arriving on link ``a`` that matches nothing leaves by the opposite link):
a chip of the tree, not the source, with no target core and one child, reached
by its parent through the same link the child leaves by.
"""
from collections import deque
from dataclasses import dataclass

from host_tools.network import NetworkError


@dataclass(frozen=True)
class RoutingEntry:
    key: int
    mask: int
    route: int                # bits 0-5 links, 6-23 cores (chip-and-kernels §4)

    def cores(self):
        return [p for p in range(18) if self.route >> (6 + p) & 1]

    def links(self):
        return [l for l in range(6) if self.route >> l & 1]


@dataclass
class Net:
    key: int
    mask: int
    source: tuple                 # chip (x, y)
    targets: set                  # {((x, y), core)}
    name: str = ""


def bfs_tree(machine, src):
    """{chip: (parent chip, link the parent uses)} of a breadth-first search."""
    parent = {src: (None, None)}
    q = deque([src])
    while q:
        c = q.popleft()
        for link in range(6):
            n = machine.neighbour(c, link)
            if n is not None and n not in parent:
                parent[n] = (c, link)
                q.append(n)
    return parent


def net_tree(machine, net, trees=None):
    """{chip: route word} of ``net``'s tree, before dropping defaultable entries."""
    trees = trees if trees is not None else {}
    if net.source not in trees:
        trees[net.source] = bfs_tree(machine, net.source)
    parent = trees[net.source]
    route = {net.source: 0}
    for chip, core in sorted(net.targets):
        if chip not in parent:
            raise NetworkError(f"{net.name}: chip {chip} is not reachable from {net.source} "
                               "over working links")
        route[chip] = route.get(chip, 0) | (1 << (6 + core))
        c = chip
        while c != net.source:
            p, link = parent[c]
            if route.get(p, 0) >> link & 1:
                route.setdefault(c, 0)
                break                          # the rest of the path is there already
            route[p] = route.get(p, 0) | (1 << link)
            route.setdefault(c, 0)
            c = p
    return route, parent


def defaultable(chip, word, net, parent):
    """True if default routing sends ``net``'s packets on from ``chip`` unchanged."""
    if chip == net.source or word >> 6:
        return False
    links = [l for l in range(6) if word >> l & 1]
    return len(links) == 1 and parent[chip][1] == links[0]


def route(nets, machine):
    tables = {c: [] for c in machine.chips}
    trees = {}
    for net in nets:
        words, parent = net_tree(machine, net, trees)
        for chip in sorted(words):
            w = words[chip]
            if w and not defaultable(chip, w, net, parent):
                tables[chip].append(RoutingEntry(net.key, net.mask, w))
    return tables


def follow(tables, machine, key, src):
    """Walk ``tables`` for a packet with ``key`` sent on chip ``src``, as the routers
    would (first match, default routing on links, drop unmatched local packets):
    the set of (chip, core) it reaches. For tests and `spinn_host routes`."""
    reached = set()
    todo = deque([(src, None)])
    seen = set()
    while todo:
        chip, arrived = todo.popleft()
        if (chip, arrived) in seen:
            continue
        seen.add((chip, arrived))
        entry = next((e for e in tables.get(chip, ()) if key & e.mask == e.key), None)
        if entry is None:
            if arrived is None:
                continue                        # a local packet nobody routes: dropped
            word = 1 << ((arrived + 3) % 6)     # straight on
        else:
            word = entry.route
        for p in range(18):
            if word >> (6 + p) & 1:
                reached.add((chip, p))
        for link in range(6):
            if word >> link & 1:
                n = machine.neighbour(chip, link)
                if n is not None:
                    todo.append((n, (link + 3) % 6))
    return reached
