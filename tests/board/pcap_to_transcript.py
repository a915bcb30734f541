"""Turn a ``spinn_emu boot --pcap`` capture into a transcript file.

    python tests/board/pcap_to_transcript.py CAPTURE.pcap -o OUT.txt [--board IP]

Every datagram from a host to the board's port 17893 or 54321 becomes a
``send`` step; every datagram from the board back to that host socket becomes
an ``expect`` step. One transcript per host socket (ip, port), in capture
order. The board is the address that receives on 17893/54321 (or --board).

Fields that legitimately differ between runs are masked, as the hand-written
transcripts do (docs/transcripts.md):

* the reply's tag byte (a transient tag 8-15, protocols §2.3) -> ``0?``;
* the VER build date, arg3 (§3.4.1) -> ``?? ?? ?? ??``;
* READ replies that cover the running sv fields clock_ms, time_ms,
  ltpc_period, unix_time, tp_timer (sv+0x10..0x23) and random (sv+0x3c);
* the board's IPv4 address anywhere in a reply -> ``$BOARD_IP``, and the
  capturing socket's address -> ``$HOST_IP`` / ``$HOST_PORT`` where they
  appear as a 4-byte IP or as IP followed by the LE port, so the transcript
  replays against a board on another address.

The output is a starting point: annotate it by hand before adding it to
tests/board/transcripts/. Only spinn_emu.pcap is imported (its reader).
"""
from __future__ import annotations

import argparse
import os
import socket
import struct
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

from spinn_emu.pcap import read_pcap  # noqa: E402

BOARD_PORTS = (17893, 54321)
SV_BASES = (0xE5007F00, 0xF5007F00)
SV_VOLATILE = [(0x10, 0x24), (0x3C, 0x40)]
CMD_NAMES = {0: "CMD_VER", 2: "CMD_READ", 3: "CMD_WRITE", 5: "CMD_FILL", 15: "CMD_COUNT",
             16: "CMD_REMAP", 17: "CMD_LINK_READ", 18: "CMD_LINK_WRITE", 19: "CMD_AR",
             20: "CMD_NNP", 21: "CMD_APP_COPY_RUN", 22: "CMD_SIG", 23: "CMD_FFD", 24: "CMD_AS",
             25: "CMD_LED", 26: "CMD_IPTAG", 28: "CMD_ALLOC", 29: "CMD_RTR", 31: "CMD_INFO",
             32: "CMD_SYNC"}
RC_NAMES = {0x80: "RC_OK", 0x81: "RC_LEN", 0x82: "RC_SUM", 0x83: "RC_CMD", 0x84: "RC_ARG",
            0x85: "RC_PORT", 0x86: "RC_TIMEOUT", 0x87: "RC_ROUTE", 0x88: "RC_CPU",
            0x89: "RC_DEAD", 0x8A: "RC_BUF", 0x8B: "RC_P2P_NOREPLY", 0x8C: "RC_P2P_REJECT",
            0x8D: "RC_P2P_BUSY", 0x8E: "RC_P2P_TIMEOUT", 0x8F: "RC_PKT_TX"}


def _hex(bs):
    return " ".join(f"{b:02x}" for b in bs)


def _tokens(payload):
    return [f"{b:02x}" for b in payload]


def _substitute(toks, payload, needle, token):
    """Replace every occurrence of `needle` in `payload` by `token` (in `toks`)."""
    if not needle:
        return
    start = 0
    while True:
        i = payload.find(needle, start)
        if i < 0:
            return
        if all(len(t) == 2 and "?" not in t for t in toks[i:i + len(needle)]):
            toks[i] = token
            for j in range(i + 1, i + len(needle)):
                toks[j] = ""
        start = i + len(needle)


def _request_lines(payload, port):
    if port != 17893 or len(payload) < 10:
        return [(_hex(payload), "")]
    lines = [(_hex(payload[0:2]), "pad"),
             (_hex(payload[2:10]), "flags tag dest_pc srce_pc dest_y dest_x srce_y srce_x")]
    scp = payload[10:]
    if len(scp) >= 4:
        cmd, seq = struct.unpack_from("<HH", scp)
        lines.append((_hex(scp[:4]), f"cmd_rc={CMD_NAMES.get(cmd, cmd)} seq={seq}"))
        if len(scp) >= 16:
            lines.append((_hex(scp[4:16]), "arg1 arg2 arg3"))
            for i in range(16, len(scp), 16):
                lines.append((_hex(scp[i:i + 16]), "data" if i == 16 else ""))
        elif len(scp) > 4:
            lines.append((_hex(scp[4:]), "short SCP header"))
    elif scp:
        lines.append((_hex(scp), ""))
    return lines


def _reply_lines(payload, req, board_ip, host_ip, host_port):
    toks = _tokens(payload)
    notes = {}
    if len(payload) >= 14:
        toks[3] = "0?"
        notes[3] = "transient tag (8-15) masked"
        rc = payload[10]
        if req is not None and len(req) >= 26 and rc == 0x80:
            cmd = int.from_bytes(req[10:12], "little")
            if cmd == 0 and len(payload) >= 26:
                toks[22:26] = ["??"] * 4
                notes[22] = "VER build date (arg3) masked"
            if cmd == 2:
                addr, length = struct.unpack_from("<II", req, 14)
                for base in SV_BASES:
                    for lo, hi in SV_VOLATILE:
                        for off in range(max(lo, addr - base), min(hi, addr - base + length)):
                            if 0 <= off - (addr - base) < len(payload) - 14:
                                toks[14 + off - (addr - base)] = "??"
                                notes.setdefault(14, "running sv clock/random fields masked")
    _substitute(toks, payload, socket.inet_aton(host_ip) + host_port.to_bytes(2, "little"),
                "$HOST_IP $HOST_PORT")
    _substitute(toks, payload, socket.inet_aton(board_ip), "$BOARD_IP")
    _substitute(toks, payload, socket.inet_aton(host_ip), "$HOST_IP")
    lines = []
    bounds = [0, 2, 10, 14] + list(range(26, len(payload) + 16, 16)) if len(payload) >= 14 else [0]
    bounds = sorted(set(b for b in bounds if b < len(payload))) + [len(payload)]
    for a, b in zip(bounds, bounds[1:]):
        text = " ".join(t for t in toks[a:b] if t)
        note = "; ".join(v for k, v in notes.items() if a <= k < b)
        if a == 0 and len(payload) >= 14:
            note = "pad"
        if a == 2 and len(payload) >= 14:
            note = "flags tag dest_pc srce_pc dest_y dest_x srce_y srce_x" + ("; " + note if note else "")
        if a == 10 and len(payload) >= 14:
            note = (f"cmd_rc={RC_NAMES.get(payload[10], hex(payload[10]))} "
                    f"seq={int.from_bytes(payload[12:14], 'little')}" + ("; " + note if note else ""))
        if text:
            lines.append((text, note))
    return lines


def convert(records, board_ip=None):
    """-> transcript text for read_pcap() records."""
    if board_ip is None:
        for src, sport, dst, dport, _ in records:
            if dport in BOARD_PORTS:
                board_ip = dst
                break
    if board_ip is None:
        raise SystemExit("pcap_to_transcript: no datagram to port 17893 or 54321 in the capture")
    by_host = {}
    for src, sport, dst, dport, payload in records:
        if dst == board_ip and dport in BOARD_PORTS:
            by_host.setdefault((src, sport), []).append(("send", dport, payload))
        elif src == board_ip and (dst, dport) in by_host:
            by_host[(dst, dport)].append(("expect", sport, payload))
    out = [f"# Converted by tests/board/pcap_to_transcript.py from a capture of board {board_ip}.",
           "# Annotate by hand before adding to tests/board/transcripts/ (docs/transcripts.md).", ""]
    for n, ((hip, hport), steps) in enumerate(by_host.items(), 1):
        out.append(f"transcript capture_{n}    # host socket {hip}:{hport}")
        out.append("  spec captured, not derived from the spec: check every byte")
        sent = set()
        pending = {}
        for kind, port, payload in steps:
            if kind == "send":
                again = (port, payload) in sent
                sent.add((port, payload))
                out.append(f"  {'send-again' if again else 'send'} {port}")
                lines = _request_lines(payload, port)
                if port == 17893 and len(payload) >= 14:
                    pending[int.from_bytes(payload[12:14], "little")] = payload
            else:
                out.append("  expect" + ("" if port == 17893 else f" from {port}"))
                seq = int.from_bytes(payload[12:14], "little") if len(payload) >= 14 else None
                lines = _reply_lines(payload, pending.get(seq), board_ip, hip, hport)
            width = max(len(t) for t, _ in lines)
            for text, note in lines:
                out.append((f"    {text.ljust(width)}" + (f"   # {note}" if note else "")).rstrip())
        out.append("")
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("pcap")
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("--board", help="board IPv4 address (default: whoever receives on 17893/54321)")
    args = ap.parse_args(argv)
    text = convert(read_pcap(args.pcap), args.board)
    with open(args.output, "w") as f:
        f.write(text)
    print(f"pcap_to_transcript: wrote {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
