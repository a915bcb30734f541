"""One function per board operation, over an :class:`ScpConnection`.

Argument packing uses the codecs of :mod:`spinn_emu.protocol.scp`
(protocols §3.4); nothing is re-declared here.
"""
import time

from spinn_emu.consts import (ALLOC_TAG_RETRY, SDRAM_SYS, SV_BASE, VCPU_BASE, VCPU_SIZE,
                              AllocOp, CpuState, IptagOp, RtrOp, ScpCmd, ScpRc, Signal)
from spinn_emu.protocol import nn
from spinn_emu.protocol.aplx import build_image
from spinn_emu.protocol.scp import (IPTAG_FLAG_STRIP, alloc_arg1, id_op_mask, ip_word,
                                    iptag_arg1, reverse_iptag_args, rtr_arg1, signal_word)
from spinn_emu.protocol.structs import (VCPU_OFF_CPU_STATE, VCPU_OFF_IOBUF, IobufHeader,
                                        RouterEntry, Sv)
from host_tools.transport import ScpError

# Which signals travel by MC (root chip only) and which by NN (protocols §3.4.7).
_SIG_NN = {Signal.SIG_INIT, Signal.SIG_PWRDN, Signal.SIG_STOP, Signal.SIG_START, Signal.SIG_EXIT}


def sdram_alloc(conn, x, y, size, app_id, tag=0):
    """CMD_ALLOC op 0; returns the pointer (raises on failure)."""
    flags = ALLOC_TAG_RETRY if tag else 0
    ptr = conn.call(x, y, 0, ScpCmd.CMD_ALLOC, alloc_arg1(AllocOp.ALLOC_SDRAM, app_id, flags),
                    size, tag, n_args=1).args[0]
    if ptr == 0:
        raise MemoryError(f"chip ({x},{y}) could not allocate {size} bytes for app {app_id}")
    return ptr


def load_routes(conn, x, y, entries, app_id):
    """Write (key, mask, route) entries at sv->sdram_sys, ALLOC_RTR, RTR load."""
    if not entries:
        return
    table = b"".join(RouterEntry.build(dict(next=i, free=0, route=r, key=k, mask=m))
                     for i, (k, m, r) in enumerate(entries))
    table += RouterEntry.build(dict(next=0xFFFF, free=0xFFFF, route=0xFFFFFFFF,
                                    key=0xFFFFFFFF, mask=0xFFFFFFFF))
    base = conn.call(x, y, 0, ScpCmd.CMD_ALLOC, alloc_arg1(AllocOp.ALLOC_RTR, app_id),
                     len(entries), n_args=1).args[0]
    if base == 0:
        raise MemoryError(f"chip ({x},{y}) has no {len(entries)} free router entries")
    conn.write(x, y, SDRAM_SYS, table)
    conn.call(x, y, 0, ScpCmd.CMD_RTR, rtr_arg1(RtrOp.RTR_LOAD, app_id, len(entries)),
              SDRAM_SYS, base)


def load_application(conn, targets, image, app_id, wait=True):
    """``targets``: {(x, y): iterable of cores}. Writes the image to each chip's
    sdram_sys and starts it there with CMD_AR."""
    for (x, y), cores in sorted(targets.items()):
        mask = 0
        for p in cores:
            mask |= 1 << p
        conn.write(x, y, SDRAM_SYS, image)
        conn.call(x, y, 0, ScpCmd.CMD_AR, id_op_mask(app_id, 1 if wait else 0, mask))


_ff_ids = iter(range(1 << 30))


def flood_fill_application(conn, targets, image, app_id, wait=True):
    """Load ``image`` on ``targets`` ({(x, y): cores}) by NN flood fill, as rig's
    load_application does (protocols §3.4.9): FFS, one FFCS per chip (its region at
    level 3 and its cores), the FFD blocks to every chip's sv->sdram_sys, FFE; each
    selected chip then starts the image on its cores (in WAIT if ``wait``)."""
    pid = next(_ff_ids) % 127 + 1
    blocks = [image[i:i + 256] for i in range(0, len(image), 256)]
    conn.call(255, 255, 0, ScpCmd.CMD_NNP, *nn.ffs_args(pid, len(blocks)))
    for (x, y), cores in sorted(targets.items()):
        mask = 0
        for p in cores:
            mask |= 1 << p
        conn.call(255, 255, 0, ScpCmd.CMD_NNP, *nn.ffcs_args(mask, nn.region_for_chip(x, y, 3)))
    base = conn.read_word(255, 255, SV_BASE + sv_offset("sdram_sys"))
    for b, data in enumerate(blocks):
        data = bytes(data) + bytes(-len(data) % 4)
        conn.call(255, 255, 0, ScpCmd.CMD_FFD, *nn.ffd_args(pid, b, len(data) // 4,
                                                             base + 256 * b), data)
    conn.call(255, 255, 0, ScpCmd.CMD_NNP, *nn.ffe_args(pid, app_id, wait))


def run_to_pause(conn, apps, app_id, timeout=30.0):
    """Load each kernel of ``apps`` ({kernel name: {(x, y): cores}}) waiting, send START
    and SYNC0 when they are ready and wait until every core has paused at the end of
    its run (what a host does for one run of an application)."""
    n = sum(len(c) for targets in apps.values() for c in targets.values())
    for name, targets in apps.items():
        load_application(conn, targets, build_image(name), app_id)
    wait_for_state(conn, app_id, CpuState.CPU_STATE_WAIT, n)
    send_signal(conn, Signal.SIG_START, app_id)
    wait_for_state(conn, app_id, CpuState.CPU_STATE_SYNC0, n)
    send_signal(conn, Signal.SIG_SYNC0, app_id)
    wait_for_state(conn, app_id, CpuState.CPU_STATE_PAUSE, n, timeout=timeout)


def send_signal(conn, signal, app_id):
    kind = 2 if signal in _SIG_NN else 0
    conn.call(255, 255, 0, ScpCmd.CMD_SIG, kind, signal_word(signal, 0xFF, app_id), 0xFFFF)


def count_state(conn, app_id, state):
    rep = conn.call(0, 0, 0, ScpCmd.CMD_COUNT, app_id, state, n_args=1,
                    expected=(ScpRc.RC_OK, ScpRc.RC_P2P_NOREPLY))
    return rep.args[0] if rep.args else 0


def wait_for_state(conn, app_id, state, n, timeout=10.0, poll=0.05):
    """Poll CMD_COUNT every ``poll`` s until ``n`` cores of ``app_id`` are in ``state``.
    A board too busy to answer one poll (cores initialising) is polled again until
    ``timeout``."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            if count_state(conn, app_id, state) >= n:
                return
        except ScpError as e:
            if e.rc is not None:                 # a real refusal, not a busy board
                raise
        time.sleep(poll)
    raise TimeoutError(f"{n} cores of app {app_id} did not reach {CpuState(state).name}")


def stop_application(conn, app_id):
    """CMD_NNP SIG0 op 5 STOP to every chip (spinnman's AppStop)."""
    conn.call(255, 255, 0, ScpCmd.CMD_NNP, *nn.app_stop_args(app_id))


def iptag_set(conn, tag, ip, port, strip=True, x=0, y=0):
    conn.call(x, y, 0, ScpCmd.CMD_IPTAG,
              iptag_arg1(IptagOp.IPTAG_SET, tag, IPTAG_FLAG_STRIP if strip else 0),
              port, ip_word(ip), n_args=1)


def reverse_iptag_set(conn, tag, rx_port, x, y, p, sdp_port=1):
    """A reverse IP tag on the Ethernet chip: UDP sent to board:``rx_port`` goes as SDP
    to core (x, y, p), port ``sdp_port`` (spinnman's ReverseIPTagSet, protocols
    §3.4.4)."""
    conn.call(0, 0, 0, ScpCmd.CMD_IPTAG, *reverse_iptag_args(tag, rx_port, x, y, p, sdp_port),
              n_args=1)


def core_state(conn, x, y, p):
    """The core's cpu_state byte from its vcpu block (protocols §7.4)."""
    return CpuState(conn.read(x, y, VCPU_BASE + VCPU_SIZE * p + VCPU_OFF_CPU_STATE, 1)[0])


def read_iobuf(conn, x, y, p):
    """The text of core ``p``'s IOBUF (SARK io_buf: next, time, ms, bytes used, then
    the text; the chain of ``next`` buffers is followed as far as it goes)."""
    ptr = conn.read_word(x, y, VCPU_BASE + VCPU_SIZE * p + VCPU_OFF_IOBUF)
    out, seen = [], set()
    n = IobufHeader.sizeof()
    while ptr and ptr not in seen:
        seen.add(ptr)
        hdr = IobufHeader.parse(conn.read(x, y, ptr, n))
        if hdr.used:
            out.append(conn.read(x, y, ptr + n, min(hdr.used, 1 << 16)))
        ptr = hdr.next
    return b"".join(out).decode("utf-8", "replace")


def sv_offset(field):
    """Byte offset of ``field`` in the sv (the Sv codec, protocols §7.1)."""
    import construct
    names = [c.name for c in Sv.subcons]
    return construct.Struct(*Sv.subcons[:names.index(field)]).sizeof()


def read_routes(conn, x, y):
    """[(key, mask, route, app_id)] of chip (x, y)'s multicast table in entry order,
    from SC&MP's copy at sv->rtr_copy, as spinnman's get_multicast_routes reads it:
    the app_id is the low byte of ``free`` (rtr_mc_set), free entries (route >=
    0xFF000000) are left out."""
    copy_ptr = conn.read_word(x, y, SV_BASE + sv_offset("rtr_copy"))
    raw = conn.read(x, y, copy_ptr, 1024 * RouterEntry.sizeof())
    out = []
    for i in range(1024):
        e = RouterEntry.parse(raw[16 * i:16 * i + 16])
        if e.route < 0xFF000000:
            out.append((e.key, e.mask, e.route & 0xFFFFFF, e.free & 0xFF))
    return out
