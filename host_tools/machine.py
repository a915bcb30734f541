"""The machine as a host discovers it: P2P table from the boot chip, then
CMD_INFO of every live chip (protocols §7.3, §3.4.11, §8.1)."""
from dataclasses import dataclass

from spinn_emu.consts import RTR_BASE_BUF, RTR_P2P_OFFSET, SV_BASE, ScpCmd
from spinn_emu.protocol.structs import (P2P_NONE, ChipInfoData, p2p_entry, p2p_word_index,
                                        split_info_arg1)


@dataclass
class ChipInfo:
    x: int
    y: int
    n_cores: int
    links: tuple
    largest_rtr_block: int
    ethernet: bool
    largest_sdram_block: int
    largest_sysram_block: int
    core_states: bytes
    ip: str
    parent_link: int


def chip_info(conn, x, y):
    rep = conn.call(x, y, 0, ScpCmd.CMD_INFO, n_args=3)
    n, links, rtr, eth = split_info_arg1(rep.args[0])
    d = ChipInfoData.parse(rep.data[:ChipInfoData.sizeof()])
    return ChipInfo(x, y, n, tuple(l for l in range(6) if links >> l & 1), rtr, bool(eth),
                    rep.args[1], rep.args[2], bytes(d.cpu_state),
                    ".".join(str(b) for b in d.ip_addr), d.parent_link)


def discover(conn):
    """{(x, y): ChipInfo} for every chip the boot chip's P2P table reaches."""
    dims = conn.read(255, 255, SV_BASE + 2, 2)
    height, width = dims[0], dims[1]
    chips = {}
    for x in range(width):
        first = p2p_word_index(x, 0)
        col = conn.read(255, 255, RTR_BASE_BUF + RTR_P2P_OFFSET + 4 * first,
                        4 * (p2p_word_index(x, height - 1) - first + 1))
        for y in range(height):
            i = p2p_word_index(x, y) - first
            if p2p_entry(int.from_bytes(col[4 * i:4 * i + 4], "little"), y) != P2P_NONE:
                chips[(x, y)] = chip_info(conn, x, y)
    return chips


def discover_machine(conn):
    """The board as a :class:`spinn_emu.machine.Machine` value (data only), built from
    what :func:`discover` finds: the sv dimensions, the chips the P2P table reaches,
    each chip's working links and core count, the Ethernet chip."""
    from spinn_emu.machine import Machine
    chips = discover(conn)
    dims = conn.read(255, 255, SV_BASE + 2, 2)
    height, width = dims[0], dims[1]
    eth = [c for c, i in chips.items() if i.ethernet]
    return Machine(f"discovered {width}x{height}", width, height, tuple(sorted(chips)),
                   {c: i.links for c, i in chips.items()},
                   eth_chip=min(eth) if eth else min(chips),
                   cores_per_chip=max(i.n_cores for i in chips.values()))
