"""FEC simulation control: the SCP commands a host sends to a running
application core on its simulation-control SDP port (front_end_common
``simulation.h``; spinnman/sPyNNaker use them to run, pause and resume).

``CMD_RUNTIME`` sets the next run as FEC's ``UpdateRuntimeMessage`` does: arg1
the tick to run until (FEC's ``run_until_timesteps``, absolute), arg2 1 for "run
until stopped", arg3 the tick the run starts at (the core has run arg3 ticks);
so the run is ``arg1 - arg3`` ticks long. The data is one word (n_sync_steps,
unused here). A paused core then
waits in the next sync state (SYNC1 after a SYNC0 start, then SYNC0, ...)
for the matching signal.
"""
from spinn_emu.protocol.regions import RUNNING_COMMAND_SDP_PORT

SIMULATION_CONTROL_PORT = RUNNING_COMMAND_SDP_PORT     # the port the SYSTEM region names
CMD_STOP = 6
CMD_RUNTIME = 7
CMD_PROVENANCE_EXIT = 8
CMD_CLEAR_IOBUF = 9
CMD_PAUSE = 10


def runtime_args(ticks, current_time=0):
    """(arg1, arg2, arg3, data) of CMD_RUNTIME: from ``current_time`` run ``ticks`` more
    (None: until stopped)."""
    now = int(current_time) & 0xFFFFFFFF
    return (now if ticks is None else (now + int(ticks)) & 0xFFFFFFFF,
            1 if ticks is None else 0, now, b"\0\0\0\0")


def runtime_ticks(arg1, arg2, arg3):
    """The length of the run a CMD_RUNTIME sets (None: until stopped)."""
    if arg2:
        return None
    return max(1, arg1 - arg3)      # a run that ends where it starts runs one tick
