"""SC&MP enumerations and SpiNN-3 facts.

Names are SC&MP's own (``include/sark.h``, ``scamp/scamp.h``,
``include/spinnaker.h``); see the project spec protocols.md for each table.
"""
from enum import IntEnum

# --- UDP ports (protocols §1) ----------------------------------------------
SCP_PORT = 17893            # srom.udp_port: SDP/SCP
BOOT_PORT = 54321           # boot ROM, unbooted chips only
DEFAULT_HOST = "127.0.0.2"  # spinnman treats 127.0.0.1 as "virtual" for SpiNN-3

# --- SDP (protocols §2) ----------------------------------------------------
SDP_BUF_SIZE = 256          # sark.h
SDPF_REPLY = 0x80
SDPF_SUM = 0x40
SDPF_NR = 0x20
PORT_SHIFT = 5
PORT_ETH = 0xFF             # port 7, cpu 31: "the host"
TAG_NONE = 0xFF
TAG_FIXED_SIZE = 8          # tags 0-7 set by the host
TAG_POOL_SIZE = 8           # transient tags 8-15
UDP_PAD = 2
SDP_HDR = 8
SCP_HDR = 16                # cmd_rc, seq, arg1-3
MAX_SDP_DATA = SCP_HDR + SDP_BUF_SIZE   # 272


class ScpCmd(IntEnum):
    """sark.h ``sark_scp_command_codes``."""
    CMD_VER = 0
    CMD_RUN = 1
    CMD_READ = 2
    CMD_WRITE = 3
    CMD_APLX = 4
    CMD_FILL = 5
    CMD_COUNT = 15
    CMD_REMAP = 16
    CMD_LINK_READ = 17
    CMD_LINK_WRITE = 18
    CMD_AR = 19
    CMD_NNP = 20
    CMD_APP_COPY_RUN = 21
    CMD_SIG = 22
    CMD_FFD = 23
    CMD_AS = 24
    CMD_LED = 25
    CMD_IPTAG = 26
    CMD_SROM = 27
    CMD_ALLOC = 28
    CMD_RTR = 29
    CMD_RSVD = 30
    CMD_INFO = 31
    CMD_SYNC = 32
    CMD_TUBE = 64


class ScpRc(IntEnum):
    """sark.h ``sark_scp_return_codes``."""
    RC_OK = 0x80
    RC_LEN = 0x81
    RC_SUM = 0x82
    RC_CMD = 0x83
    RC_ARG = 0x84
    RC_PORT = 0x85
    RC_TIMEOUT = 0x86
    RC_ROUTE = 0x87
    RC_CPU = 0x88
    RC_DEAD = 0x89
    RC_BUF = 0x8A
    RC_P2P_NOREPLY = 0x8B
    RC_P2P_REJECT = 0x8C
    RC_P2P_BUSY = 0x8D
    RC_P2P_TIMEOUT = 0x8E
    RC_PKT_TX = 0x8F


class AllocOp(IntEnum):
    """scamp.h ``alloc_cmd_e`` (CMD_ALLOC arg1 bits 7:0)."""
    ALLOC_SDRAM = 0
    FREE_SDRAM = 1
    FREE_SDRAM_ID = 2
    ALLOC_RTR = 3
    FREE_RTR = 4
    FREE_RTR_ID = 5
    SDRAM_SPACE = 6
    HEAP_TAG_PTR = 7


ALLOC_LOCK = 1
ALLOC_ID = 2
ALLOC_TAG_RETRY = 4         # extra_flags bit 2 (protocols §3.4.5)


class RtrOp(IntEnum):
    """CMD_RTR arg1 bits 7:0 (scamp-cmd.c ``cmd_rtr``)."""
    RTR_INIT = 0
    RTR_CLEAR = 1
    RTR_LOAD = 2
    RTR_FR = 3


class IptagOp(IntEnum):
    """CMD_IPTAG arg1 bits 23:16 (scamp.h)."""
    IPTAG_NEW = 0
    IPTAG_SET = 1
    IPTAG_GET = 2
    IPTAG_CLR = 3
    IPTAG_TTO = 4


# iptag_t flags (scamp.h)
IPFLAG_VALID = 0x8000
IPFLAG_TRANS = 0x4000
IPFLAG_ARP = 0x2000
IPFLAG_USE_SENDER = 0x0400
IPFLAG_REVERSE = 0x0200
IPFLAG_STRIP = 0x0100
IPTAG_SIZE = 32
TAG_TTO_DEFAULT = 9         # 2.56 s


class Signal(IntEnum):
    """sark.h ``signal_e``."""
    SIG_INIT = 0
    SIG_PWRDN = 1
    SIG_STOP = 2
    SIG_START = 3
    SIG_SYNC0 = 4
    SIG_SYNC1 = 5
    SIG_PAUSE = 6
    SIG_CONT = 7
    SIG_EXIT = 8
    SIG_TIMER = 9
    SIG_USR0 = 10
    SIG_USR1 = 11
    SIG_USR2 = 12
    SIG_USR3 = 13


class CpuState(IntEnum):
    """sark.h ``cpu_state_e`` (protocols §7.4)."""
    CPU_STATE_DEAD = 0
    CPU_STATE_PWRDN = 1
    CPU_STATE_RTE = 2
    CPU_STATE_WDOG = 3
    CPU_STATE_INIT = 4
    CPU_STATE_WAIT = 5
    CPU_STATE_SARK = 6
    CPU_STATE_RUN = 7
    CPU_STATE_SYNC0 = 8
    CPU_STATE_SYNC1 = 9
    CPU_STATE_PAUSE = 10
    CPU_STATE_EXIT = 11
    CPU_STATE_IDLE = 15


class NnCmd(IntEnum):
    """scamp.h NN opcodes (NN key bits 27:24)."""
    NN_CMD_SIG0 = 0
    NN_CMD_RTRC = 1
    NN_CMD_LTPC = 2
    NN_CMD_SIG1 = 4
    NN_CMD_P2PC = 5
    NN_CMD_FFS = 6
    NN_CMD_FFCS = 7
    NN_CMD_P2PB = 8
    NN_CMD_LKSYN = 9
    NN_CMD_NISYN = 10
    NN_CMD_BIFF = 11
    NN_CMD_FBS = 12
    NN_CMD_FBD = 13
    NN_CMD_FBE = 14
    NN_CMD_FFE = 15


# --- the chip (chip-and-kernels §1); a board's shape is a Machine (spinn_emu/machine.py)
NUM_CPUS = 18
NUM_LINKS = 6


# --- memory map (protocols §7, spinnaker.h) -----------------------------------
SDRAM_BASE_BUF = 0x60000000
SDRAM_BASE_UNBUF = 0x70000000
SDRAM_SIZE = 128 * 1024 * 1024
SYSRAM_BASE_BUF = 0xE5000000
SYSRAM_BASE_UNBUF = 0xF5000000
SYSRAM_SIZE = 32 * 1024
RTR_BASE_BUF = 0xE1000000
RTR_DGC0 = 0x300                # the 16 diagnostic counters, from RTR_BASE (spinnaker.h)
RTR_DIAG_COUNTERS = RTR_BASE_BUF + RTR_DGC0   # where SpiNNMan reads them (16 words)
RTR_BASE_UNBUF = 0xF1000000
RTR_P2P_OFFSET = 0x10000        # P2P table at RTR_BASE + 0x10000
P2P_TABLE_WORDS = 8192
P2P_INIT = 0x00DB6DB6

SV_BASE = 0xF5007F00            # sv (unbuffered alias of 0xE5007F00)
SV_SIZE = 256
VCPU_BASE = 0xE5007000
VCPU_SIZE = 128
SDRAM_BUFS = 0x60000000
SDRAM_BASE_USER = 0x60240000    # 0x60000000 + 18 x 32768 x 4
SDRAM_SYS = 0x67800000          # SDRAM_TOP - 8 MB
SYS_HEAP_BASE = 0x67840000
SDRAM_TOP = 0x68000000
SYSRAM_USER_BASE = 0xE5000100
SYSRAM_HEAP_BASE = 0xE5000100 + 1024 * 4
SYSRAM_HEAP_TOP = 0xE5007000
IOBUF_SIZE = 16384
MC_TABLE_SIZE = 1024
RTR_ALLOC_FIRST = 1

# SC&MP version (include/version.h)
SCAMP_NAME = b"SC&MP/SpiNNaker"
SARK_NAME = b"SARK/SpiNNaker"
SLLT_VER_STR = b"4.0.0"
SLLT_VER_NUM = 0x040000
BOOT_LED0_SPINN3 = 0x00000502
