"""CMD_VER and CMD_INFO (scamp-cmd.c cmd_ver / cmd_info; protocols §3.4.1, §3.4.11)."""
from spinn_emu import consts as C
from spinn_emu.core.scamp.dispatch import ok
from spinn_emu.protocol.structs import ChipInfoData, info_arg1
from spinn_emu.router.p2p import p2p_lookup

BUILD_DATE = 1760000000      # arg3 of VER: our build's "unix time" (a fixed value)


def cmd_ver(chip, req, ctx):
    """arg1 = p2p_addr << 16 | phys << 8 | virt (p2p 0xFFFF until ready);
    arg2 = 0xFFFF0000 | SDP_BUF_SIZE; arg3 = build date; data = name, version."""
    p2p = chip.p2p_addr if chip.ready else 0xFFFF
    cpu = ctx.core
    name = C.SCAMP_NAME if cpu == 0 else C.SARK_NAME
    return ok((p2p << 16) | (cpu << 8) | cpu, 0xFFFF0000 | C.SDP_BUF_SIZE, BUILD_DATE,
              data=name + b"\0" + C.SLLT_VER_STR + b"\0")


def link_bitmap(chip):
    bits = 0
    for l in chip.links:
        bits |= 1 << l
    return bits


def cmd_info(chip, req, ctx):
    """arg1 = cores | links << 8 | largest router block << 14 | eth up << 25;
    arg2/arg3 = largest free SDRAM / SysRAM block; data = 18 cpu states,
    eth_addr, ip_addr, parent link (7 on the root)."""
    states = bytes(chip.cpu_state(p) for p in range(C.NUM_CPUS))
    parent = 7 if chip.is_eth else p2p_lookup(chip.p2p, *chip.machine.eth_chip)
    ip = chip.mem.read(C.SV_BASE + 0xF0, 4)
    data = ChipInfoData.build(dict(cpu_state=states, eth_addr=0, ip_addr=ip, parent_link=parent))
    return ok(info_arg1(C.NUM_CPUS, link_bitmap(chip), chip.mc.max_free(), chip.is_eth),
              chip.sdram_heap.max_free(), chip.sysram_heap.max_free(), data=data)
