"""Loading a core's configuration as FEC does: allocate SDRAM (tag 200 + p),
write the data-spec pointer table and the regions, point vcpu user0 at the
table (protocols §7.2). Region layouts come from spinn_emu.protocol."""
from spinn_emu.consts import VCPU_BASE, VCPU_SIZE
from spinn_emu.protocol.sdram_layout import layout_regions
from host_tools.controller import sdram_alloc

USER0 = 112
DSG_TAG_BASE = 200          # FEC: the region table is allocated with tag 200 + core


def load_regions(conn, x, y, p, app_id, regions):
    """``regions``: {region id: bytes | reserved size}. Returns the RegionLayout."""
    size = layout_regions(0, regions).total_size
    base = sdram_alloc(conn, x, y, size, app_id, tag=DSG_TAG_BASE + p)
    lay = layout_regions(base, regions)
    for addr, data in lay.writes:
        conn.write(x, y, addr, data)
    conn.write(x, y, VCPU_BASE + VCPU_SIZE * p + USER0, base.to_bytes(4, "little"))
    return lay
