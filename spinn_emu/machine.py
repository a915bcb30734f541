"""The machine as data: which chips a board has, how their links join them,
which chip has the Ethernet, how many cores each has.

A :class:`Machine` is built once by the supervisor from ``--board`` and passed
to every part that needs the board's shape (chips, P2P tables, the tick
engine, CMD_INFO, counting); nothing else holds a SpiNN-3 shape. Links follow
chip-and-kernels §1.2: link ``l`` of (x, y) leads to (x + dx, y + dy) with the
deltas E, NE, N, W, SW, S, wrapping at ``width`` / ``height`` where the board
wraps, and the far end receives on link ``(l + 3) % 6``.

Boards (``Machine.named``):

* ``spinn3``: the 2x2 SpiNN-3, links of its partial torus (§1.3), Ethernet on (0,0);
* ``mesh:WxH``: a synthetic W x H hexagonal mesh without wrap-around (chips on
  opposite edges are not neighbours; e.g. ``mesh:3x1`` is a line of three chips,
  so a packet from (0,0) to (2,0) crosses two routers), Ethernet on (0,0).
"""
from __future__ import annotations

from dataclasses import dataclass, field

LINK_DELTAS = ((1, 0), (1, 1), (0, 1), (-1, 0), (-1, -1), (0, -1))  # E NE N W SW S
LINK_NAMES = ("E", "NE", "N", "W", "SW", "S")
CORES_PER_CHIP = 18

# chip-and-kernels §1.3: the SpiNN-3's working links
_SPINN3_LINKS = {
    (0, 0): (0, 1, 2, 5),
    (0, 1): (0, 1, 2, 5),
    (1, 0): (2, 3, 4, 5),
    (1, 1): (2, 3, 4, 5),
}


class MachineError(ValueError):
    """A board description that does not describe a machine."""


@dataclass(frozen=True)
class Machine:
    """A board: its chips (in index order: x, then y), their working links and
    neighbours, the Ethernet chip, cores per chip, and what is dead."""
    name: str
    width: int
    height: int
    chips: tuple                      # ((x, y), ...) live chips, index order
    links: dict                       # {(x, y): (link, ...)} working links, sorted
    eth_chip: tuple = (0, 0)
    cores_per_chip: int = CORES_PER_CHIP
    wrap: bool = True                 # links wrap around at the edges
    dead_cores: dict = field(default_factory=dict)   # {(x, y): (core, ...)}

    # --- topology ------------------------------------------------------------------
    def neighbour(self, chip, link):
        """The chip ``link`` of ``chip`` leads to, or None (no such working link)."""
        if link not in self.links.get(chip, ()):
            return None
        dx, dy = LINK_DELTAS[link]
        x, y = chip[0] + dx, chip[1] + dy
        if self.wrap:
            x, y = x % self.width, y % self.height
        n = (x, y)
        return n if n in self._index else None

    def index(self, chip) -> int:
        return self._index[chip]

    @property
    def n_chips(self) -> int:
        return len(self.chips)

    def neighbour_table(self):
        """``nb[c][l]``: index of the chip link ``l`` of chip ``c`` reaches, or -1."""
        return [[-1 if (n := self.neighbour(c, l)) is None else self._index[n]
                 for l in range(6)] for c in self.chips]

    def __post_init__(self):
        object.__setattr__(self, "_index", {c: i for i, c in enumerate(self.chips)})
        for c, ls in self.links.items():
            for l in ls:
                n = self.neighbour(c, l)
                if n is None or (l + 3) % 6 not in self.links.get(n, ()):
                    raise MachineError(f"{self.name}: link {l} of chip {c} has no far end")
        if self.eth_chip not in self._index:
            raise MachineError(f"{self.name}: Ethernet chip {self.eth_chip} is not on the board")

    # --- boards --------------------------------------------------------------------
    @classmethod
    def spinn3(cls) -> "Machine":
        chips = tuple(sorted(_SPINN3_LINKS))
        return cls("spinn3", 2, 2, chips, dict(_SPINN3_LINKS))

    @classmethod
    def mesh(cls, width: int, height: int) -> "Machine":
        if not (1 <= width <= 256 and 1 <= height <= 256) or width * height > 4096:
            raise MachineError(f"mesh:{width}x{height}: width and height must be 1..256 "
                               f"and the board at most 4096 chips")
        chips = tuple((x, y) for x in range(width) for y in range(height))
        links = {}
        for x, y in chips:
            links[(x, y)] = tuple(l for l, (dx, dy) in enumerate(LINK_DELTAS)
                                  if 0 <= x + dx < width and 0 <= y + dy < height)
        return cls(f"mesh:{width}x{height}", width, height, chips, links, wrap=False)

    @classmethod
    def named(cls, text: str) -> "Machine":
        """``spinn3`` or ``mesh:WxH``; MachineError with one line otherwise."""
        if text == "spinn3":
            return cls.spinn3()
        if text.startswith("mesh:"):
            try:
                w, h = (int(v) for v in text[5:].lower().split("x"))
            except ValueError:
                raise MachineError(f"board {text!r}: expected mesh:WxH, e.g. mesh:3x1") from None
            return cls.mesh(w, h)
        raise MachineError(f"unknown board {text!r}; expected spinn3 or mesh:WxH")
