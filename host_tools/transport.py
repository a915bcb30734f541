"""SCP over UDP, as a host sees it (protocols §2-§3).

One connected UDP socket to ``board:17893``; a 16-bit sequence counter;
requests are retried with the same seq after a timeout and on the retryable
return codes (we use spinnman's set: RC_TIMEOUT, RC_P2P_TIMEOUT, RC_LEN,
RC_P2P_NOREPLY, RC_P2P_BUSY). Transfers are split into 256-byte chunks.
Codecs come from :mod:`spinn_emu.protocol`; nothing here touches emulator
internals.
"""
import socket
import time

from spinn_emu.consts import BOOT_PORT, PORT_ETH, SCP_PORT, ScpCmd, ScpRc
from spinn_emu.protocol.boot import boot_packets, encode_boot
from spinn_emu.protocol.errors import ProtocolError
from spinn_emu.protocol.scp import ScpRequest, decode_reply, encode_request, split_reply_header
from spinn_emu.protocol.sdp import SdpMessage, decode_udp, encode_udp

WINDOW = 8                      # SCP requests in flight (spinnman's default)
RETRY_CODES = {ScpRc.RC_TIMEOUT, ScpRc.RC_P2P_TIMEOUT, ScpRc.RC_LEN, ScpRc.RC_P2P_NOREPLY,
               ScpRc.RC_P2P_BUSY}


class ScpError(Exception):
    """A request failed: timeout, or a fatal return code."""

    def __init__(self, text, rc=None):
        super().__init__(text)
        self.rc = rc


class ScpConnection:
    def __init__(self, host, port=SCP_PORT, timeout=0.5, retries=5):
        self.host = host
        self.timeout = timeout
        self.retries = retries
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.connect((host, port))
        self.seq = 0
        self.refused = False        # an ICMP "port unreachable" came back: no board there

    def close(self):
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def send_sdp(self, msg):
        """Send one SDP message without waiting for anything."""
        self.sock.send(encode_udp(msg))

    def call(self, x, y, p, cmd, arg1=0, arg2=0, arg3=0, data=b"", n_args=0,
             expected=(ScpRc.RC_OK,), port=0):
        """Send an SCP request and return its :class:`ScpReply`."""
        self.seq = (self.seq + 1) & 0xFFFF
        seq = self.seq
        req = encode_request(ScpRequest(cmd, seq, arg1, arg2, arg3, data))
        msg = SdpMessage(0x87, 0xFF, (port << 5) | p, PORT_ETH, x, y, 0, 0, req)
        raw = encode_udp(msg)
        last = None
        for _ in range(self.retries):
            self.sock.send(raw)
            end = time.monotonic() + self.timeout
            while True:
                left = end - time.monotonic()
                if left <= 0:
                    last = "timeout"
                    break
                self.sock.settimeout(left)
                try:
                    data_in = self.sock.recv(1024)
                except socket.timeout:
                    last = "timeout"
                    break
                except ConnectionRefusedError:       # ICMP port unreachable (loopback)
                    self.refused = True
                    last = "nothing listens on that UDP port"
                    break
                try:
                    rep_msg = decode_udp(data_in)
                    rc, rseq = split_reply_header(rep_msg.data)
                except ProtocolError:
                    continue
                if rseq != seq:
                    continue
                if rc in RETRY_CODES and rc not in expected:
                    last = f"return code 0x{rc:02x}"
                    time.sleep(0.1)
                    break
                if rc not in expected:
                    raise ScpError(f"command {cmd} to ({x},{y},{p}) failed: "
                                   f"{_rc_name(rc)}", rc)
                return decode_reply(rep_msg.data, n_args if rc == ScpRc.RC_OK else 0)
        raise ScpError(f"command {cmd} to ({x},{y},{p}) failed after {self.retries} tries: {last}")

    # --- memory, chunked to 256 bytes --------------------------------------------
    def read(self, x, y, addr, length, p=0):
        out = bytearray()
        while length:
            n = min(256, length)
            typ = 2 if addr % 4 == 0 and n % 4 == 0 else 1 if addr % 2 == 0 and n % 2 == 0 else 0
            out += self.call(x, y, p, ScpCmd.CMD_READ, addr, n, typ).data
            addr += n
            length -= n
        return bytes(out)

    def write(self, x, y, addr, data, p=0, window=WINDOW):
        """Write ``data`` in 256-byte CMD_WRITEs, up to ``window`` in flight (as
        spinnman's SCP pipeline); each is retried on timeout like :meth:`call`."""
        chunks = []
        pos = 0
        while pos < len(data):
            chunk = bytes(data[pos:pos + 256])
            a = addr + pos
            n = len(chunk)
            typ = 2 if a % 4 == 0 and n % 4 == 0 else 1 if a % 2 == 0 and n % 2 == 0 else 0
            chunks.append((a, n, typ, chunk))
            pos += n
        if window <= 1 or len(chunks) <= 1:
            for a, n, typ, chunk in chunks:
                self.call(x, y, p, ScpCmd.CMD_WRITE, a, n, typ, chunk)
            return
        self._pipelined(x, y, p, ScpCmd.CMD_WRITE, chunks, window)

    def _pipelined(self, x, y, p, cmd, chunks, window):
        pending = {}                  # seq -> [raw, deadline, tries, chunk]
        todo = list(reversed(chunks))
        while todo or pending:
            while todo and len(pending) < window:
                a, n, typ, chunk = todo.pop()
                self.seq = (self.seq + 1) & 0xFFFF
                req = encode_request(ScpRequest(cmd, self.seq, a, n, typ, chunk))
                raw = encode_udp(SdpMessage(0x87, 0xFF, p, PORT_ETH, x, y, 0, 0, req))
                self.sock.send(raw)
                pending[self.seq] = [raw, time.monotonic() + self.timeout, 1, a]
            soonest = min(v[1] for v in pending.values())
            self.sock.settimeout(max(0.0, soonest - time.monotonic()) or 1e-4)
            try:
                data_in = self.sock.recv(1024)
            except (socket.timeout, ConnectionRefusedError):
                now = time.monotonic()
                for seq, v in pending.items():
                    if v[1] <= now:
                        if v[2] >= self.retries:
                            raise ScpError(f"command {cmd} to ({x},{y},{p}) at 0x{v[3]:08x} "
                                           f"failed after {self.retries} tries: timeout")
                        self.sock.send(v[0])
                        v[1], v[2] = now + self.timeout, v[2] + 1
                continue
            try:
                rep = decode_udp(data_in)
                rc, rseq = split_reply_header(rep.data)
            except ProtocolError:
                continue
            v = pending.get(rseq)
            if v is None:
                continue
            if rc == ScpRc.RC_OK:
                del pending[rseq]
            elif rc in RETRY_CODES and v[2] < self.retries:
                self.sock.send(v[0])
                v[1], v[2] = time.monotonic() + self.timeout, v[2] + 1
            else:
                raise ScpError(f"command {cmd} to ({x},{y},{p}) at 0x{v[3]:08x} failed: "
                               f"{_rc_name(rc)}", rc)

    def read_word(self, x, y, addr):
        return int.from_bytes(self.read(x, y, addr, 4), "little")


def _rc_name(rc):
    try:
        return ScpRc(rc).name
    except ValueError:
        return f"0x{rc:02x}"


def send_boot_image(host, image, delay=0.01):
    """Send a boot image to ``host:54321`` (START, DATA..., END)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.connect((host, BOOT_PORT))
        for pkt in boot_packets(image):
            s.send(encode_boot(pkt))
            time.sleep(delay)
    finally:
        s.close()
