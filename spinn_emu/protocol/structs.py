"""Memory-resident structures the clients read (protocols §3.4.4, §3.4.6, §3.4.11, §7).

Offsets follow ``sark.h`` (``sv_t``, ``vcpu_t``), ``scamp.h`` (``iptag_t``) and
the router copy-table entry of ``cmd_rtr``. Each is a construct Struct whose
``sizeof()`` is checked against the C size at import.
"""
from construct import Array, Bytes, Int8ul, Int16ul, Int32sl, Int32ul, Int64ul, Padding, Struct

from spinn_emu.protocol.errors import ProtocolError

# sv_t, 256 bytes at 0xF5007F00 (protocols §7.1).
Sv = Struct(
    "p2p_addr" / Int16ul,        # 00 (x << 8) | y
    "p2p_dims" / Int16ul,        # 02 (w << 8) | h
    "dbg_addr" / Int16ul,        # 04
    "p2p_up" / Int8ul,           # 06
    "last_id" / Int8ul,          # 07
    "eth_addr" / Int16ul,        # 08
    "hw_ver" / Int8ul,           # 0a
    "eth_up" / Int8ul,           # 0b
    "p2pb_repeats" / Int8ul,     # 0c
    "p2p_sql" / Int8ul,          # 0d
    "clk_div" / Int8ul,          # 0e
    "tp_scale" / Int8ul,         # 0f
    "clock_ms" / Int64ul,        # 10
    "time_ms" / Int16ul,         # 18
    "ltpc_period" / Int16ul,     # 1a
    "unix_time" / Int32ul,       # 1c
    "tp_timer" / Int32ul,        # 20
    "cpu_clk" / Int16ul,         # 24
    "mem_clk" / Int16ul,         # 26
    "forward" / Int8ul,          # 28
    "retry" / Int8ul,            # 29
    "peek_time" / Int8ul,        # 2a
    "led_period" / Int8ul,       # 2b
    "netinit_bc_wait" / Int8ul,  # 2c
    "netinit_phase" / Int8ul,    # 2d
    "p2p_root" / Int16ul,        # 2e
    "led0" / Int32ul,            # 30
    "led1" / Int32ul,            # 34
    "clock_drift" / Int32sl,     # 38
    "random" / Int32ul,          # 3c
    "root_chip" / Int8ul,        # 40
    "num_buf" / Int8ul,          # 41
    "boot_delay" / Int8ul,       # 42
    "soft_wdog" / Int8ul,        # 43
    "sync_alignment" / Int32ul,  # 44
    "sysram_heap" / Int32ul,     # 48
    "sdram_heap" / Int32ul,      # 4c
    "iobuf_size" / Int32ul,      # 50
    "sdram_bufs" / Int32ul,      # 54
    "sysbuf_size" / Int32ul,     # 58
    "boot_sig" / Int32ul,        # 5c
    "mem_ptr" / Int32ul,         # 60
    "lock" / Int8ul,             # 64
    "link_en" / Int8ul,          # 65
    "last_biff_id" / Int8ul,     # 66
    "bt_flags" / Int8ul,         # 67
    "shm_root" / Bytes(8),       # 68
    "utmp" / Array(4, Int32ul),  # 70
    "status_map" / Bytes(20),    # 80
    "p2v_map" / Bytes(20),       # 94
    "v2p_map" / Bytes(20),       # a8
    "num_cpus" / Int8ul,         # bc
    "rom_cpus" / Int8ul,         # bd
    "board_addr" / Int16ul,      # be
    "sdram_base" / Int32ul,      # c0
    "sysram_base" / Int32ul,     # c4
    "sdram_sys" / Int32ul,       # c8
    "vcpu_base" / Int32ul,       # cc
    "sys_heap" / Int32ul,        # d0
    "rtr_copy" / Int32ul,        # d4
    "hop_table" / Int32ul,       # d8
    "alloc_tag" / Int32ul,       # dc
    "rtr_free" / Int16ul,        # e0
    "p2p_active" / Int16ul,      # e2
    "app_data" / Int32ul,        # e4
    "shm_buf" / Int32ul,         # e8
    "mbox_flags" / Int32ul,      # ec
    "ip_addr" / Bytes(4),        # f0
    "fr_copy" / Int32ul,         # f4
    "board_info" / Int32ul,      # f8
    "sw_ver" / Int32ul,          # fc
)

# Offsets of the sv fields we patch at run time.
SV_OFF = {name: off for name, off in (
    ("p2p_addr", 0x00), ("p2p_dims", 0x02), ("clock_ms", 0x10), ("time_ms", 0x18),
    ("unix_time", 0x1C), ("netinit_phase", 0x2D), ("clock_drift", 0x38),
    ("iobuf_size", 0x50), ("ip_addr", 0xF0), ("rtr_free", 0xE0), ("fr_copy", 0xF4),
)}

# vcpu_t, 128 bytes at vcpu_base + 128 * p (protocols §7.2).
Vcpu = Struct(
    "r" / Array(8, Int32ul),     # 0
    "psr" / Int32ul,             # 32
    "sp" / Int32ul,              # 36
    "lr" / Int32ul,              # 40
    "rt_code" / Int8ul,          # 44
    "phys_cpu" / Int8ul,         # 45
    "cpu_state" / Int8ul,        # 46
    "app_id" / Int8ul,           # 47
    "mbox_ap_msg" / Int32ul,     # 48
    "mbox_mp_msg" / Int32ul,     # 52
    "mbox_ap_cmd" / Int8ul,      # 56
    "mbox_mp_cmd" / Int8ul,      # 57
    "sw_count" / Int16ul,        # 58
    "sw_file" / Int32ul,         # 60
    "sw_line" / Int32ul,         # 64
    "time" / Int32ul,            # 68
    "app_name" / Bytes(16),      # 72
    "iobuf" / Int32ul,           # 88
    "sw_ver" / Int32ul,          # 92
    Padding(16),                 # 96
    "user" / Array(4, Int32ul),  # 112
)
VCPU_OFF_RT_CODE = 44
VCPU_OFF_CPU_STATE = 46
VCPU_OFF_APP_ID = 47
VCPU_OFF_TIME = 68
VCPU_OFF_APP_NAME = 72
VCPU_OFF_IOBUF = 88
VCPU_OFF_SW_VER = 92
VCPU_OFF_USER0 = 112

# iptag_t, 32 bytes (protocols §3.4.4).
IpTag = Struct(
    "ip" / Bytes(4),
    "mac" / Bytes(6),
    "tx_port" / Int16ul,
    "timeout" / Int16ul,
    "flags" / Int16ul,
    "count" / Int32ul,
    "rx_port" / Int16ul,
    "dest_addr" / Int16ul,
    "dest_port" / Int8ul,
    Padding(7),
)

# Router copy-table / load-table entry, 16 bytes (protocols §3.4.6).
RouterEntry = Struct(
    "next" / Int16ul,
    "free" / Int16ul,
    "route" / Int32ul,
    "key" / Int32ul,
    "mask" / Int32ul,
)

# CMD_INFO reply data after arg1-3 (protocols §3.4.11): 26 bytes.
ChipInfoData = Struct(
    "cpu_state" / Bytes(18),
    "eth_addr" / Int16ul,
    "ip_addr" / Bytes(4),
    "parent_link" / Int16ul,
)

# IOBUF block header (protocols §7.2: spinnman reads '<I8xI').
IobufHeader = Struct(
    "next" / Int32ul,
    "time" / Int32ul,
    "ms" / Int32ul,
    "ptr" / Int32ul,            # bytes used
)

for _s, _n in ((Sv, 256), (Vcpu, 128), (IpTag, 32), (RouterEntry, 16),
               (ChipInfoData, 26), (IobufHeader, 16)):
    assert _s.sizeof() == _n, (_s, _s.sizeof(), _n)


def parse_exact(fmt, raw, what):
    """Parse ``raw`` with ``fmt``, requiring exactly ``fmt.sizeof()`` bytes."""
    n = fmt.sizeof()
    if len(raw) != n:
        raise ProtocolError(f"{what} must be {n} bytes, got {len(raw)}")
    return fmt.parse(raw)


def info_arg1(n_cores, link_bitmap, largest_rtr_block, eth_up):
    """CMD_INFO arg1: cores 4:0, links 13:8, router block 24:14, Ethernet up 25."""
    return ((n_cores & 0x1F) | ((link_bitmap & 0x3F) << 8)
            | ((largest_rtr_block & 0x7FF) << 14) | ((1 if eth_up else 0) << 25))


def split_info_arg1(word):
    return word & 0x1F, (word >> 8) & 0x3F, (word >> 14) & 0x7FF, (word >> 25) & 1


# --- IOBUF (SARK ``io_buf``): a 16-byte header, then the text ------------------------

IobufHeader = Struct(
    "next" / Int32ul,           # the next buffer of the chain (0: none)
    "time" / Int32ul,
    "ms" / Int32ul,
    "used" / Int32ul,           # bytes of text that follow
)
IOBUF_OFF_USED = 12


# --- the P2P table (protocols §7.3): 3 bits per destination, 8 per word ---------------

P2P_NONE = 6                    # no route
P2P_MONITOR = 7                 # this chip


def p2p_word_index(x, y):
    """The word of the P2P table that holds destination (x, y): ``x * 32 + y // 8``."""
    return x * 32 + y // 8


def p2p_entry(word, y):
    """Destination y's 3-bit code in its word (0-5 link, 6 none, 7 this chip)."""
    return (int(word) >> (3 * (y % 8))) & 7


def p2p_set_entry(word, y, code):
    sh = 3 * (y % 8)
    return (int(word) & ~(7 << sh)) | ((code & 7) << sh)
