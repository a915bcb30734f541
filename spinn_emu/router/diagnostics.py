"""Router registers at RTR_BASE (0xE1000000): control, status, dump, the
diagnostic enable/reset word, the fixed route, 16 diagnostic filters and
counters (chip-and-kernels §2.6-§2.7, spinnaker.h ``RTR_*``).

The register file is a uint32 array mapped into the chip's memory, so SCP
READ/WRITE see exactly these words; writing RTR_DGEN (0x2C) resets the
counters whose bits 31:16 are set, as the hardware does.
"""
import numpy as np

from spinn_emu.consts import RTR_DGC0

RTR_CONTROL = 0x00
RTR_STATUS = 0x04
RTR_ESTAT = 0x14
RTR_DGEN = 0x2C
RTR_FR = 0x84
RTR_DGF0 = 0x200
REG_WORDS = 0x400 // 4

# Counter indices (SpiNNMan router_diagnostics.py)
LOC_MC, EXT_MC, LOC_PP, EXT_PP, LOC_NN, EXT_NN, LOC_FR, EXT_FR = range(8)
DUMP_MC, DUMP_PP, DUMP_NN, DUMP_FR = range(8, 12)

# The twelve filters SARK programs at boot (sark_hw.c dgf_init): LOC/EXT x
# MC/PP/NN/FR, then DUMP x 4 (chip-and-kernels §2.7).
_DGF_INIT = (
    0x01FE7CF1, 0x01FEBCF1, 0x01FE7CF2, 0x01FEBCF2,
    0x01FE7CF4, 0x01FEBCF4, 0x01FE7CF8, 0x01FEBCF8,
    0x0001FCF1, 0x0001FCF2, 0x0001FCF4, 0x0001FCF8,
)


#: the diagnostic counters' words in a register file
COUNTER_WORDS = slice(RTR_DGC0 // 4, RTR_DGC0 // 4 + 16)


class RouterRegisters:
    """One router's register file; ``regs``: where to keep it (a worker keeps its
    chips' as rows of one array, so a tick adds every router's counters at once)."""

    def __init__(self, monitor=0, regs=None):
        self.regs = np.zeros(REG_WORDS, np.uint32) if regs is None else regs
        self.regs[:] = 0
        # SC&MP: RTR_CONTROL = 0x00400001 | monitor << 8 (wait1 0x40, wait2 0)
        self.regs[RTR_CONTROL // 4] = 0x00400001 | (monitor << 8)
        self.regs[RTR_DGEN // 4] = 0xFFFF
        for i, f in enumerate(_DGF_INIT):
            self.regs[RTR_DGF0 // 4 + i] = f
        self.counters = self.regs[RTR_DGC0 // 4:RTR_DGC0 // 4 + 16]

    def on_write(self, off, ln):
        """Memory write hook: RTR_DGEN bits 31:16 reset counters."""
        if off <= RTR_DGEN < off + ln:
            v = int(self.regs[RTR_DGEN // 4])
            for i in range(16):
                if v & (1 << (16 + i)):
                    self.counters[i] = 0
            self.regs[RTR_DGEN // 4] = v & 0xFFFF

    @property
    def fixed_route(self):
        return int(self.regs[RTR_FR // 4])

    @fixed_route.setter
    def fixed_route(self, route):
        self.regs[RTR_FR // 4] = route & 0xFFFFFFFF
