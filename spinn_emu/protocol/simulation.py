"""FEC simulation control: the SCP commands a host sends to a running
application core on its simulation-control SDP port (front_end_common
``simulation.h``; spinnman/sPyNNaker use them to run, pause and resume).

``CMD_RUNTIME`` sets the next run: arg1 the ticks to run, arg2 1 for "run
until stopped", arg3 the time the host thinks the core has reached; the data
is one word (FEC's "pause and resume" flag, unused here). A paused core then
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
    """(arg1, arg2, arg3, data) of CMD_RUNTIME: run ``ticks`` more (None: until stopped)."""
    return (0 if ticks is None else int(ticks), 1 if ticks is None else 0,
            int(current_time) & 0xFFFFFFFF, b"\0\0\0\0")
