"""proc_route_msg (scamp-3.c): where an SDP message goes next.

Other chip -> P2P over the links (RC_ROUTE if no route, RC_P2P_TIMEOUT if
the next chip is dead); PORT_ETH -> out through an IP tag on the Ethernet
chip; cpu >= num_cpus -> RC_CPU; the monitor's port 0 -> scamp_debug (any
other monitor port -> RC_PORT); an application core's port 0 -> SARK; its
ports 1-7 -> the core's kernel.
"""
from spinn_emu.consts import NUM_CPUS, PORT_ETH, CpuState, ScpRc
from spinn_emu.core.scamp.dispatch import Ctx, err, scp_dispatch
from spinn_emu.router.p2p import P2P_NONE, p2p_lookup

_HALTED = (CpuState.CPU_STATE_DEAD, CpuState.CPU_STATE_PWRDN, CpuState.CPU_STATE_RTE,
           CpuState.CPU_STATE_WDOG)


def _refuse(chip, msg, rc):
    if msg.dest_port_cpu != PORT_ETH:       # never answer a reply
        seq = int.from_bytes(msg.data[2:4], "little") if len(msg.data) >= 4 else 0
        Ctx(chip, msg, seq).finish(err(rc))


def proc_route_msg(chip, msg):
    if (msg.dest_x, msg.dest_y) != chip.me:
        if p2p_lookup(chip.p2p, msg.dest_x, msg.dest_y) == P2P_NONE:
            _refuse(chip, msg, ScpRc.RC_ROUTE)
        elif not chip.forward_sdp(msg):
            _refuse(chip, msg, ScpRc.RC_P2P_TIMEOUT)
        return
    if msg.dest_port_cpu == PORT_ETH:
        if chip.eth is not None:
            chip.eth.send_out(msg)
        return
    cpu = msg.dest_cpu
    if cpu >= NUM_CPUS:
        _refuse(chip, msg, ScpRc.RC_CPU)
    elif cpu == 0:
        if msg.dest_port != 0:
            _refuse(chip, msg, ScpRc.RC_PORT)
        else:
            scp_dispatch(chip, msg, 0)
    else:
        core = chip.cores[cpu]
        if msg.dest_port == 0:
            if core.state in _HALTED:
                _refuse(chip, msg, ScpRc.RC_TIMEOUT)    # no SARK there to answer
            else:
                scp_dispatch(chip, msg, cpu)
        else:
            core.on_sdp(msg)
