"""Place: slices onto application cores of the discovered machine.

``place(slices, machine, strategy="spread", live_output=False) ->
({slice index: ((x, y), core)}, gatherer (chip, core) or None)``

* Core 0 of every chip is its monitor (SC&MP); cores the machine reports dead
  are never used.
* The live packet gatherer (when a population sends live output) and the
  injectors go on the Ethernet chip, as sPyNNaker puts them: their UDP traffic
  leaves and enters there.
* ``spread`` (the default) deals the other slices out over the chips in order of
  distance from the Ethernet chip, in turn (slice k on chip k mod n),
  so the work is shared by every chip (and by the emulator's worker processes);
  ``fill`` fills a chip before using the next, as sPyNNaker's default placer
  does, which keeps projections between neighbouring populations on one chip.
"""
from collections import deque

from host_tools.network import NetworkError

STRATEGIES = ("spread", "fill")


def chip_order(machine):
    """Chips by hop distance from the Ethernet chip (BFS over working links), ties
    by coordinates."""
    dist = hop_distances(machine, machine.eth_chip)
    return sorted(machine.chips, key=lambda c: (dist.get(c, 1 << 30), c))


def hop_distances(machine, src):
    dist = {src: 0}
    q = deque([src])
    while q:
        c = q.popleft()
        for link in machine.links.get(c, ()):
            n = machine.neighbour(c, link)
            if n is not None and n not in dist:
                dist[n] = dist[c] + 1
                q.append(n)
    return dist


def free_cores(machine, chip, busy=()):
    dead = set(machine.dead_cores.get(chip, ())) | set(busy)
    return [p for p in range(1, machine.cores_per_chip) if p not in dead]


def place(slices, machine, strategy="spread", live_output=False, busy=None):
    """``busy``: {chip: cores} in use already (another application), as discovery
    reports them (CMD_INFO core states); they are left alone like dead ones."""
    if strategy not in STRATEGIES:
        raise NetworkError(f"placer {strategy!r} is not one of {', '.join(STRATEGIES)}")
    free = {c: free_cores(machine, c, (busy or {}).get(c, ())) for c in machine.chips}
    eth = machine.eth_chip
    placements = {}

    def take(chip, what):
        if not free[chip]:
            raise NetworkError(f"no free core on chip {chip} for {what} (the Ethernet chip "
                               "holds the gatherer and the injectors)")
        return chip, free[chip].pop(0)

    gatherer = take(eth, "the live packet gatherer") if live_output else None
    for s in slices:
        if s.pop.model == "injector":
            placements[s.index] = take(eth, s.label)
    rest = [s for s in slices if s.pop.model != "injector"]
    total = sum(len(v) for v in free.values())
    if len(rest) > total:
        raise NetworkError(f"the network needs {len(rest)} more cores, the machine has "
                           f"{total} free ({len(machine.chips)} chips)")
    order = chip_order(machine)
    if strategy == "fill":
        chips = (c for c in order for _ in range(len(free[c])))
        for s in rest:
            placements[s.index] = take(next(chips), s.label)
    else:
        k = 0
        for s in rest:
            while not free[order[k % len(order)]]:
                k += 1
            placements[s.index] = take(order[k % len(order)], s.label)
            k += 1
    return placements, gatherer
