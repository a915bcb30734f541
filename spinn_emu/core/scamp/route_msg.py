"""proc_route_msg (scamp-3.c): where an SDP message goes next.

Other chip -> P2P over the links (RC_ROUTE if no route, RC_P2P_TIMEOUT if
the next chip is dead); PORT_ETH -> out through an IP tag on the Ethernet
chip; cpu >= num_cpus -> RC_CPU; the monitor's port 0 -> scamp_debug (any
other monitor port -> RC_PORT); an application core's port 0 -> SARK; its
ports 1-7 -> the core's kernel. Ours: the monitor's port 7, from a core of the
board, is the last hop of an emulated fixed-route stream (see _fixed_route_hop).
"""
from spinn_emu.consts import NUM_CPUS, PORT_ETH, CpuState, ScpRc
from spinn_emu.core.scamp.dispatch import Ctx, err, scp_dispatch
from spinn_emu.core.scamp.udp_out import packed_datas
from spinn_emu.router.p2p import P2P_NONE, p2p_lookup

_HALTED = (CpuState.CPU_STATE_DEAD, CpuState.CPU_STATE_PWRDN, CpuState.CPU_STATE_RTE,
           CpuState.CPU_STATE_WDOG)


def _refuse(chip, msg, rc):
    if msg.dest_port_cpu != PORT_ETH:       # never answer a reply
        seq = int.from_bytes(msg.data[2:4], "little") if len(msg.data) >= 4 else 0
        Ctx(chip, msg, seq).finish(err(rc))


#: the monitor port where a board core's fixed-route stream (FEC's data out, emulated as
#: SDP: spinn_emu/core/kernels/extra_monitor.py) takes its last hop; not open to hosts
FIXED_ROUTE_PORT = 7


def _fixed_route_hop(chip, msg):
    """Deliver to the cores this chip's fixed route names (router FR register, processor
    bits 6-23), as a fixed-route packet arriving here would be."""
    route = chip.rtr.fixed_route
    for p in range(1, NUM_CPUS):
        if route & (1 << (6 + p)):
            chip.cores[p].on_sdp(msg)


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
        if msg.dest_port == FIXED_ROUTE_PORT and msg.srce_port_cpu != PORT_ETH:
            _fixed_route_hop(chip, msg)
        elif msg.dest_port != 0:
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


def proc_route_packed(chip, msg, raw, ends, n):
    """:func:`proc_route_msgs` of ``msg`` with each of the packets ``raw[ends[i - 1]:
    ends[i]]`` (i < n; a live gatherer's packing) as its data: on the Ethernet chip,
    PORT_ETH ones go to its IP tag packed (``Ethernet.send_out_packed``)."""
    if (msg.dest_x, msg.dest_y) == chip.me and msg.dest_port_cpu == PORT_ETH:
        if chip.eth is not None:
            chip.eth.send_out_packed(msg, raw, ends, n)
        return
    proc_route_msgs(chip, msg, packed_datas(raw, ends, n))


def proc_route_msgs(chip, msg, datas):
    """:func:`proc_route_msg` of ``msg`` with each of ``datas`` as its data, in turn
    (messages that differ only in their data: a live gatherer's packets of a tick). The
    decision depends on the header alone, so it is taken once: on the Ethernet chip,
    PORT_ETH messages go to its IP tag together."""
    if (msg.dest_x, msg.dest_y) == chip.me and msg.dest_port_cpu == PORT_ETH:
        if chip.eth is not None:
            chip.eth.send_out_many(msg, datas)
        return
    for data in datas:
        proc_route_msg(chip, msg.replace(data=data))
