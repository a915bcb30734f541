"""The ``idle`` kernel: initialises, waits in SYNC0, counts ticks while running.

The tick count is kept in vcpu ``user1`` so a host can read it by SCP.
"""
from spinn_emu.protocol.structs import VCPU_OFF_USER0


class IdleKernel:
    name = "idle"

    def __init__(self, core):
        self.core = core
        self.ticks = 0

    def initialise(self):
        self.core.log("idle: initialised, waiting for sync\n")

    def tick(self):
        self.ticks += 1
        self.core.write_vcpu(VCPU_OFF_USER0 + 4, self.ticks)

    def on_signal(self, sig):
        pass

    def on_sdp(self, msg):
        pass

    def stop(self):
        self.core.log(f"idle: stopped after {self.ticks} ticks\n")
