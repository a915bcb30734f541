"""udp_pkt / eth_send_msg (scamp-3.c): the Ethernet chip's UDP face.

* 54321: boot packets while unbooted (START, DATA..., END; protocols §4);
  ignored once booted.
* 17893: SDP. Ignored entirely until booted, so spinnman decides to boot.
  The source address is overwritten with this chip's; (255,255) means this
  chip; a reply-expecting request with tag 0xFF gets a transient tag (8-15)
  recording the sender, or is dropped if all 8 are busy.
* reverse IP tag ports: the datagram becomes the SDP data of a message to the
  tag's core.
* Replies and IP-tag output leave from 17893 (or the reverse tag's port).

17893 is two sockets in one SO_REUSEPORT group: a classic BPF program in the
kernel (:data:`_STEER_BY_DEST_CPU`) sends SDP for the monitor (dest cpu 0) to
the first and everything else (EIEIO and SCP for application cores) to the
second, so each has its own receive queue and a flood of events cannot crowd
SCP to SC&MP out; the monitor's queue is also drained first, and again every
``APP_BATCH`` datagrams of the other. Where the kernel refuses the program,
one socket serves both (as before).

A retried request (same sender, same bytes, within RETRY_WINDOW) is not run
again: the cached reply is resent, or the retry is dropped while the first is
still in flight.
"""
import logging
import socket
import struct
import time
from collections import OrderedDict

from spinn_emu import consts as C
from spinn_emu.core.scamp import udp_out
from spinn_emu.core.scamp.iptags import IpTagTable
from spinn_emu.pcap import PcapWriter
from spinn_emu.protocol.boot import (BOOT_BLOCK_BYTES, BOOT_MAX_BLOCKS, BOOT_SV_LENGTH,
                                     BOOT_SV_OFFSET, BootOp, decode_boot)
from spinn_emu.protocol.errors import ProtocolError
from spinn_emu.protocol.sdp import SdpMessage, decode_udp, encode_udp

log = logging.getLogger("spinn_emu.eth")
RETRY_WINDOW = 3.0
DEDUPE_MAX = 4096
BOOT_READY_DELAY = 0.3          # END -> VER answers with real coordinates (< 1 s)


APP_BATCH = 16                  # application datagrams between two looks at the monitor's queue


def _udp(host, port, reuse_port=False):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    if reuse_port:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    s.bind((host, port))
    s.setblocking(False)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    return s


# Classic BPF (struct sock_filter: code, jt, jf, k) run on each datagram to 17893
# with the UDP header pulled: A = payload[4] (the SDP dest_port_cpu byte, after the
# 2 pad bytes and flags, tag; protocols §2.2); cpu 0 -> socket 0 (SC&MP), else 1.
_STEER_BY_DEST_CPU = (
    (0x30, 0, 0, 4),            # ldb [4]
    (0x54, 0, 0, 0x1F),         # and #0x1f
    (0x15, 1, 0, 0),            # jeq #0 -> ret #0
    (0x06, 0, 0, 1),            # ret #1: application cores
    (0x06, 0, 0, 0),            # ret #0: the monitor
)
SO_ATTACH_REUSEPORT_CBPF = 51


def _scp_sockets(host):
    """(monitor socket, application socket or None) bound to host:17893."""
    mon = _udp(host, C.SCP_PORT, reuse_port=True)
    try:
        app = _udp(host, C.SCP_PORT, reuse_port=True)
    except OSError:
        return mon, None
    try:
        import ctypes
        prog = b"".join(struct.pack("<HBBI", *ins) for ins in _STEER_BY_DEST_CPU)
        buf = ctypes.create_string_buffer(prog, len(prog))
        fprog = struct.pack("HxxxxxxQ", len(_STEER_BY_DEST_CPU), ctypes.addressof(buf))
        mon.setsockopt(socket.SOL_SOCKET, SO_ATTACH_REUSEPORT_CBPF, fprog)
    except (OSError, ImportError) as e:
        log.info("SCP steering by dest cpu not available (%s): one socket for 17893", e)
        app.close()
        return mon, None
    return mon, app


class Ethernet:
    def __init__(self, chip, host, pcap_path=None):
        self.chip = chip
        self.host = host
        chip.iptags = self.tags = IpTagTable()
        # 54321 first: it is bound exclusively, so a second board on a busy address
        # fails here before its 17893 sockets could join the first board's
        # SO_REUSEPORT group
        self.boot = _udp(host, C.BOOT_PORT)
        self.scp, self.scp_app = _scp_sockets(host)
        self.reverse = {}                        # rx_port -> socket
        self.dedupe = OrderedDict()              # (ip, port, bytes) -> [expiry, reply|None]
        self.pcap = PcapWriter(pcap_path) if pcap_path else None
        self._sockaddrs = {}                     # (ip, port) -> sockaddr_in (udp_out)
        udp_out.warm_up()
        self.boot_rx = None
        self.dropped = 0
        chip.sel.register(self.scp, 1, lambda s: self._on_udp(s, C.SCP_PORT))
        if self.scp_app is not None:
            chip.sel.register(self.scp_app, 1, self._on_app_udp)
        chip.sel.register(self.boot, 1, self._on_boot)
        chip.call_every(0.05, self._housekeeping)

    def close(self):
        for s in [self.scp, self.scp_app, self.boot, *self.reverse.values()]:
            if s is not None:
                s.close()
        if self.pcap:
            self.pcap.close()

    def _capture(self, src, sport, dst, dport, payload):
        if self.pcap:
            self.pcap.write(src, sport, dst, dport, payload)

    def _housekeeping(self):
        now = time.monotonic()
        self.tags.expire(now)
        while self.dedupe:
            k, v = next(iter(self.dedupe.items()))
            if v[0] > now and len(self.dedupe) <= DEDUPE_MAX:
                break
            self.dedupe.popitem(last=False)

    # --- boot (scamp-boot.c / boot ROM) ------------------------------------------
    def _on_boot(self, sock):
        for _ in range(64):
            try:
                data, (ip, port) = sock.recvfrom(4096)
            except BlockingIOError:
                return
            self._capture(ip, port, self.host, C.BOOT_PORT, data)
            if self.chip.booted:
                continue                          # SC&MP has left the boot ROM
            try:
                pkt = decode_boot(data)
            except ProtocolError as e:
                log.debug("boot packet dropped: %s", e)
                continue
            self._boot_packet(pkt)

    def _boot_packet(self, pkt):
        if pkt.opcode == BootOp.FLOOD_FILL_START:
            n = pkt.operand3 + 1
            self.boot_rx = {"n": n, "blocks": {}} if n <= BOOT_MAX_BLOCKS else None
        elif pkt.opcode == BootOp.FLOOD_FILL_BLOCK and self.boot_rx is not None:
            block = pkt.operand1 & 0xFF
            if block < self.boot_rx["n"] and 4 <= len(pkt.data) <= BOOT_BLOCK_BYTES:
                self.boot_rx["blocks"][block] = pkt.data       # a block carries >= 1 word
        elif pkt.opcode == BootOp.FLOOD_FILL_CONTROL and self.boot_rx is not None:
            rx, self.boot_rx = self.boot_rx, None
            if pkt.operand1 != 1:
                log.info("boot END with operand1 %d (not 1) ignored", pkt.operand1)
                return
            if len(rx["blocks"]) != rx["n"]:
                log.info("boot image incomplete (%d of %d blocks): still unbooted",
                         len(rx["blocks"]), rx["n"])
                return
            image = b"".join(rx["blocks"][i] for i in range(rx["n"]))
            if len(image) < BOOT_SV_OFFSET + BOOT_SV_LENGTH:
                log.info("boot image of %d bytes has no system variables (bytes %d..%d): "
                         "still unbooted", len(image), BOOT_SV_OFFSET,
                         BOOT_SV_OFFSET + BOOT_SV_LENGTH - 1)
                return
            sv = image[BOOT_SV_OFFSET:BOOT_SV_OFFSET + BOOT_SV_LENGTH]
            log.info("booted from a %d-byte image", len(image))
            from spinn_emu.chip import NnOp
            ready_at = time.monotonic() + BOOT_READY_DELAY
            self.chip.boot_now(sv, ready_at)
            self.chip.flood(NnOp.BOOT, extra=struct.pack("<d", ready_at) + sv)

    # --- SDP intake (udp_pkt) -------------------------------------------------------
    def _on_udp(self, sock, rx_port, n=64):
        """Take up to ``n`` datagrams; True if there may be more."""
        for _ in range(n):
            try:
                data, (ip, port) = sock.recvfrom(4096)
            except BlockingIOError:
                return False
            except OSError:
                return False
            self._capture(ip, port, self.host, rx_port, data)
            if not self.chip.booted:
                continue                          # unbooted: SCP is ignored
            try:
                if rx_port == C.SCP_PORT:
                    self._sdp_in(data, ip, port)
                else:
                    self._reverse_in(rx_port, data, ip, port)
            except Exception:
                log.exception("datagram from %s:%d dropped", ip, port)
        return True

    def _on_app_udp(self, sock):
        """17893's application queue, a batch at a time, with the monitor's between."""
        for _ in range(64 // APP_BATCH):
            self._on_udp(self.scp, C.SCP_PORT)
            if not self._on_udp(sock, C.SCP_PORT, APP_BATCH):
                return

    def _sdp_in(self, data, ip, port):
        try:
            msg = decode_udp(data)
        except ProtocolError:
            self.dropped += 1
            return
        me = self.chip
        flags = msg.flags & ~C.SDPF_SUM & 0xFF    # proc_route_msg: SDPF_SUM is cleared
        dest_x, dest_y = msg.dest_x, msg.dest_y
        if msg.dest_addr == 0xFFFF:
            dest_x, dest_y = me.x, me.y
        tag = msg.tag
        key = None
        if flags & C.SDPF_REPLY:
            key = (ip, port, bytes(data[2:]))
            seen = self.dedupe.get(key)
            if seen is not None and seen[0] > time.monotonic():
                if seen[1] is not None:
                    self._send(self.scp, seen[1], ip, port)
                return
            if tag == C.TAG_NONE:
                tag = self.tags.new_transient(bytes(int(o) for o in ip.split(".")), port, key)
                if tag is None:
                    self.dropped += 1            # all 8 pool tags busy: SC&MP drops it
                    return
            self.dedupe[key] = [time.monotonic() + RETRY_WINDOW, None]
        me.route_sdp(SdpMessage(flags, tag, msg.dest_port_cpu, msg.srce_port_cpu, dest_x,
                                dest_y, me.x, me.y, msg.data, msg.pad))

    def _reverse_in(self, rx_port, data, ip, port):
        for t in range(C.TAG_FIXED_SIZE):
            e = self.tags.tags[t]
            if e.valid and e.reverse and e.rx_port == rx_port:
                if len(data) > C.MAX_SDP_DATA:
                    self.dropped += 1
                    return
                msg = SdpMessage(0x07, t, e.dest_port, C.PORT_ETH, e.dest_addr >> 8,
                                 e.dest_addr & 0xFF, self.chip.x, self.chip.y, bytes(data))
                e.count += 1
                self.chip.route_sdp(msg)
                return

    # --- output (eth_send_msg) --------------------------------------------------------
    def _send(self, sock, payload, ip, port):
        try:
            sock.sendto(payload, (ip, port))
        except OSError as e:
            log.debug("send to %s:%d failed: %s", ip, port, e)
            return
        if self.pcap:                   # (getsockname is a syscall: only when capturing)
            self._capture(self.host, sock.getsockname()[1], ip, port, payload)

    def send_out(self, msg, data=None):
        """eth_send_msg: ``msg`` (with ``data`` instead of its own, if given) out through
        its IP tag; False if the tag cannot send."""
        t = msg.tag
        if t >= len(self.tags.tags):
            return False
        e = self.tags.tags[t]
        if not e.valid or e.tx_port == 0:
            return False
        if data is not None and not e.strip:
            msg = msg.replace(data=data)
        payload = msg.data if data is None else data
        if not e.strip:
            payload = encode_udp(msg)
        sock = self.reverse.get(e.rx_port, self.scp) if e.reverse else self.scp
        self._send(sock, payload, e.ip_str, e.tx_port)
        e.count += 1
        if e.flags & C.IPFLAG_TRANS:
            if e.dedupe_key is not None and e.dedupe_key in self.dedupe:
                self.dedupe[e.dedupe_key][1] = payload
            self.tags.clear(t)
        return True

    def _plain_tag(self, tag):
        """IP tag ``tag`` if it is valid, stripping, not transient and has a port (a
        live output's usual tag: every packet of a tick goes out the same way), else
        None."""
        e = self.tags.tags[tag] if tag < len(self.tags.tags) else None
        if e is None or not e.valid or not e.strip or e.flags & C.IPFLAG_TRANS \
                or e.tx_port == 0:
            return None
        return e

    def send_out_many(self, msg, datas):
        """:meth:`send_out` of ``msg`` with each of ``datas`` in turn (a live gatherer's
        packets of a tick), as each would be sent on its own; through a plain tag
        (:meth:`_plain_tag`) the tag is looked at once."""
        e = self._plain_tag(msg.tag)
        if e is None:
            for data in datas:
                if not self.send_out(msg, data):
                    return
            return
        sock = self.reverse.get(e.rx_port, self.scp) if e.reverse else self.scp
        ip, port, send = e.ip_str, e.tx_port, self._send
        for data in datas:
            send(sock, data, ip, port)
        e.count += len(datas)

    def send_out_packed(self, msg, raw, ends, n):
        """:meth:`send_out_many` of the packets ``raw[ends[i - 1]:ends[i]]`` (i < n; a
        live gatherer's packing): through a plain tag (:meth:`_plain_tag`), with no
        capture to write, all sent from one compiled call (:mod:`.udp_out`)."""
        e = self._plain_tag(msg.tag)
        if e is None or self.pcap:
            self.send_out_many(msg, udp_out.packed_datas(raw, ends, n))
            return
        sock = self.reverse.get(e.rx_port, self.scp) if e.reverse else self.scp
        key = (e.ip_str, e.tx_port)
        addr = self._sockaddrs.get(key)
        if addr is None:
            addr = self._sockaddrs[key] = udp_out.sockaddr_in(*key)
        failed = udp_out.send_packets(sock.fileno(), raw, ends, n, addr)
        if failed:
            log.debug("send to %s:%d: %d of %d packets failed", *key, failed, n)
        e.count += n

    # --- reverse IP tags ------------------------------------------------------------------
    def open_reverse(self, tag, rx_port):
        if rx_port in self.reverse:
            return True
        try:
            s = _udp(self.host, rx_port)
        except OSError as e:
            log.info("reverse IP tag %d: cannot bind %s:%d: %s", tag, self.host, rx_port, e)
            return False
        self.reverse[rx_port] = s
        self.chip.sel.register(s, 1, lambda sock, p=rx_port: self._on_udp(sock, p))
        return True

    def close_reverse(self, tag):
        e = self.tags.tags[tag]
        others = [t for t in range(C.TAG_FIXED_SIZE) if t != tag and self.tags.tags[t].valid
                  and self.tags.tags[t].reverse and self.tags.tags[t].rx_port == e.rx_port]
        s = self.reverse.pop(e.rx_port, None) if not others else None
        if s is not None:
            self.chip.sel.unregister(s)
            s.close()
