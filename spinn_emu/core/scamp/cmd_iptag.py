"""CMD_IPTAG (scamp-3.c cmd_iptag; protocols §3.4.4, §5.6).

arg1: flags 31:28 (28 strip, 29 reverse, 30 use-sender), timeout 27:24,
op 23:16, reverse-tag dest port/cpu 15:8, tag 7:0. SET/NEW reply arg1 = tag
(FEC's live-output handshake relies on that 18-byte reply); TTO replies
``8 << 24 | 8 << 16 | 32 << 8 | old tto``.
"""
from spinn_emu.consts import (IPFLAG_REVERSE, IPFLAG_STRIP, IPFLAG_USE_SENDER, IPFLAG_VALID,
                              IPTAG_SIZE, SCP_PORT, BOOT_PORT, SDP_BUF_SIZE, TAG_FIXED_SIZE,
                              TAG_POOL_SIZE, IptagOp, ScpRc)
from spinn_emu.core.scamp.dispatch import err, ok
from spinn_emu.core.scamp.iptags import N_TAGS, IpTagEntry
from spinn_emu.protocol.scp import (IPTAG_FLAG_REVERSE, IPTAG_FLAG_STRIP,
                                    IPTAG_FLAG_USE_SENDER, split_iptag_arg1, split_iptag_dest)


def _requester(chip, ctx):
    """(ip bytes, udp port) of whoever sent this request, from its transient tag."""
    t = ctx.msg.tag
    if chip.eth is not None and TAG_FIXED_SIZE <= t < N_TAGS:
        e = chip.iptags.tags[t]
        if e.valid:
            return e.ip, e.tx_port
    return None, None


def _set(chip, req, ctx, tag, flags, timeout, dest_port_cpu):
    reverse = bool(flags & IPTAG_FLAG_REVERSE)
    entry = IpTagEntry(timeout=timeout,
                       flags=IPFLAG_VALID | (IPFLAG_STRIP if flags & IPTAG_FLAG_STRIP else 0)
                       | (IPFLAG_REVERSE if reverse else 0)
                       | (IPFLAG_USE_SENDER if flags & IPTAG_FLAG_USE_SENDER else 0))
    dest_addr, port = split_iptag_dest(req.arg2)
    if reverse:
        if tag >= TAG_FIXED_SIZE or port in (0, SCP_PORT, BOOT_PORT):
            return err(ScpRc.RC_ARG)
        entry.rx_port = port
        entry.dest_addr = dest_addr
        entry.dest_port = dest_port_cpu
        ip, _ = _requester(chip, ctx)
        entry.ip = ip or b"\0\0\0\0"
        if chip.eth is not None and not chip.eth.open_reverse(tag, port):
            return err(ScpRc.RC_ARG)
    else:
        ip = req.arg3.to_bytes(4, "little")
        entry.tx_port = port
        if req.arg3 == 0:
            rip, rport = _requester(chip, ctx)
            if rip is None:
                return err(ScpRc.RC_ARG)
            entry.ip = rip
            if flags & IPTAG_FLAG_USE_SENDER:
                entry.tx_port = rport
        else:
            entry.ip = ip
    old = chip.iptags.tags[tag]
    if old.reverse and chip.eth is not None and not (reverse and old.rx_port == entry.rx_port):
        chip.eth.close_reverse(tag)             # its old port, unless another tag shares it
    chip.iptags.tags[tag] = entry
    return ok(tag)


def cmd_iptag(chip, req, ctx):
    flags, timeout, op, dest_port_cpu, tag = split_iptag_arg1(req.arg1)
    table = chip.iptags
    if op > IptagOp.IPTAG_TTO or tag >= N_TAGS:
        return err(ScpRc.RC_ARG)
    if op == IptagOp.IPTAG_NEW:
        t = table.free_pool_tag()
        if t is None:
            return ok(0xFF)
        return _set(chip, req, ctx, t, flags, timeout, dest_port_cpu)
    if op == IptagOp.IPTAG_SET:
        return _set(chip, req, ctx, tag, flags, timeout, dest_port_cpu)
    if op == IptagOp.IPTAG_GET:
        n = req.arg2
        if n == 0 or n * IPTAG_SIZE > SDP_BUF_SIZE or tag + n > N_TAGS:
            return err(ScpRc.RC_ARG)
        return ok(data=b"".join(table.tags[t].build() for t in range(tag, tag + n)))
    if op == IptagOp.IPTAG_CLR:
        if table.tags[tag].reverse and chip.eth is not None:
            chip.eth.close_reverse(tag)
        table.clear(tag)
        return ok()
    old = table.tto                                    # IPTAG_TTO
    if req.arg2 < 16:
        table.tto = req.arg2
    return ok((TAG_FIXED_SIZE << 24) | (TAG_POOL_SIZE << 16) | (IPTAG_SIZE << 8) | old)
