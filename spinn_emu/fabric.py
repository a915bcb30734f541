"""Inter-chip links between the chip processes.

Each chip process owns one Unix datagram socket, its *inbox*, named in the
board's private abstract namespace (:func:`inbox_path`). A frame sent on link ``l`` goes to the inbox of the chip
that link reaches, tagged with the link it arrives on, ``(l + 3) % 6``
(chip-and-kernels §1.2). Only the links of the SpiNN-3 partial torus exist
(§1.3). A dead neighbour shows as a refused send: the link is down.

Frame (our fabric's own format, never seen by a host): see :data:`Frame`.
"""
import socket
import struct
from collections import deque
from enum import IntEnum

from construct import GreedyBytes, Int8ul, Int16ul, Struct

from spinn_emu.consts import link_dest


class FrameKind(IntEnum):
    SDP = 1            # an SDP message (header + data) travelling by P2P
    NN = 2             # a nearest-neighbour flood (signals, stop, flood fill, boot)
    PEEK = 3           # read a neighbour's memory over a link (NN peek)
    PEEK_REPLY = 4
    POKE = 5           # write a neighbour's memory over a link (NN poke)
    POKE_REPLY = 6
    COUNT = 7          # P2P core-state count request (CMD_COUNT, legacy SIG count)
    COUNT_REPLY = 8
    MC = 9             # multicast packets (the tick engine)
    PING = 10          # liveness probe: ignored by the receiver


Frame = Struct(
    "kind" / Int8ul,
    "link" / Int8ul,       # arrival link at the receiver; 0xFF = not over a link
    "src_x" / Int8ul,
    "src_y" / Int8ul,
    "dst_x" / Int8ul,
    "dst_y" / Int8ul,
    "hops" / Int16ul,
    "payload" / GreedyBytes,
)
FRAME_HDR = 8
MAX_HOPS = 32
MAX_BACKLOG = 4096          # frames queued per link for a full neighbour inbox
# The same header precompiled for the per-tick path (tested against Frame).
_FRAME_HDR = struct.Struct("<BBBBBBH")
assert _FRAME_HDR.size == FRAME_HDR


class RawFrame:
    """A received frame: header fields plus the payload bytes."""
    __slots__ = ("kind", "link", "src_x", "src_y", "dst_x", "dst_y", "hops", "payload")

    def __init__(self, raw, n=None):
        """``raw``: the frame's bytes (or a buffer whose first ``n`` bytes are)."""
        (self.kind, self.link, self.src_x, self.src_y, self.dst_x, self.dst_y,
         self.hops) = _FRAME_HDR.unpack_from(raw)
        self.payload = bytes(raw[FRAME_HDR:n]) if n is not None else raw[FRAME_HDR:]


def inbox_path(board_ns, x, y):
    """The address of chip (x, y)'s inbox: a Linux abstract socket name (leading
    NUL) under the board's namespace, so nothing is left in the file system
    however the board ends; the kernel frees the name with the process."""
    return f"\0{board_ns}/chip_{x}_{y}"


class Fabric:
    """One chip's end of the links."""

    def __init__(self, board_ns, me, links):
        self.board_ns = board_ns
        self.me = me
        self.links = tuple(sorted(links))
        self.neighbour = {l: link_dest(me[0], me[1], l) for l in self.links}
        self.paths = {l: inbox_path(board_ns, *n) for l, n in self.neighbour.items()}
        self.backlog = {l: deque() for l in self.links}
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(inbox_path(board_ns, *me))
        self.sock.setblocking(False)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.sent = 0
        self.refused = 0
        self._rbuf = bytearray(1 << 20)
        self._rview = memoryview(self._rbuf)

    def fileno(self):
        return self.sock.fileno()

    def close(self):
        self.sock.close()

    def send_link(self, link, kind, payload, dst=(0, 0), src=None, hops=0):
        """Send a frame out on ``link``; False if the link is absent or down."""
        if link not in self.neighbour:
            return False
        nx, ny = self.neighbour[link]
        src = src or self.me
        frame = _FRAME_HDR.pack(kind, (link + 3) % 6, src[0], src[1], dst[0], dst[1], hops) + payload
        q = self.backlog[link]
        if q:                                   # keep the link's order behind queued frames
            if len(q) >= MAX_BACKLOG:
                self.refused += 1
                return False
            q.append(frame)
            return True
        try:
            self.sock.sendto(frame, self.paths[link])
        except BlockingIOError:
            # the neighbour's inbox is full (Linux queues few datagrams per Unix
            # socket): it is alive and draining; queue the frame, the loop flushes it
            q.append(frame)
            return True
        except OSError:
            self.refused += 1
            return False
        self.sent += 1
        return True

    @property
    def pending(self):
        """Frames are queued for a full neighbour inbox."""
        return any(self.backlog.values())

    def flush(self):
        """Send what the full inboxes can take now, in order (the chip loop calls this)."""
        for link, q in self.backlog.items():
            while q:
                try:
                    self.sock.sendto(q[0], self.paths[link])
                except BlockingIOError:
                    break
                except OSError:                 # the neighbour died: its frames are lost
                    self.refused += len(q)
                    q.clear()
                    break
                q.popleft()
                self.sent += 1

    def peer_alive(self, link):
        """Is the process at the far end of ``link`` still there? A full inbox counts
        as alive; a refused send (its socket closed: the process died) does not."""
        return self.try_send(link, FrameKind.PING, b"") >= 0

    def try_send(self, link, kind, payload):
        """Like :meth:`send_link` (no P2P fields), but tells a full inbox from a down
        link: 1 sent, 0 the neighbour's inbox is full (try again later), -1 down."""
        path = self.paths.get(link)
        if path is None:
            return -1
        if self.backlog[link]:
            self.flush()
            if self.backlog[link]:
                return 0                        # older frames first
        try:
            self.sock.sendto(_FRAME_HDR.pack(kind, (link + 3) % 6, self.me[0], self.me[1],
                                             0, 0, 0) + payload, path)
        except BlockingIOError:
            return 0
        except OSError:
            self.refused += 1
            return -1
        self.sent += 1
        return 1

    def recv(self):
        """-> :class:`RawFrame` (the fields of :data:`Frame`), or None when empty."""
        try:
            # into a buffer kept for it: recv(1 MiB) would allocate (and free) a MiB
            # per call, a few times per tick
            n = self.sock.recv_into(self._rbuf)
        except BlockingIOError:
            return None
        if n < FRAME_HDR:
            return None
        return RawFrame(self._rview, n)
