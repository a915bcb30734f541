"""Inter-chip links, whoever hosts the chips.

Chips live in *worker* processes (``spinn_emu/worker.py``), several to a
worker. A frame a chip sends on link ``l`` goes to the chip that link reaches
(:meth:`Machine.neighbour`), tagged with the link it arrives on, ``(l + 3) %
6`` (chip-and-kernels §1.2), and with that chip's index (``to``):

* to a chip of the same worker it is queued in memory and handed over by the
  worker's loop (in order, never re-entrantly);
* to a chip of another worker it goes through the one :class:`Transport` of
  the sending worker: a Unix datagram to the other worker's inbox, an
  abstract socket (``inbox_path``), so nothing is left in the file system
  however the board ends. Another transport (shared-memory rings, MPI for
  boards that outgrow one machine) replaces this class without touching chips.

Only working links of the :class:`~spinn_emu.machine.Machine` exist. The
chips of a worker that died are unreachable: a send to them is refused, the
link is down. Frames addressed to a worker itself (``to = TO_WORKER``) carry
its tick engine's messages.

Frame (our fabric's own format, never seen by a host): see :data:`Frame`.
"""
import socket
import struct
import time
from collections import deque
from enum import IntEnum

from construct import GreedyBytes, Int8ul, Int16ul, Struct


class FrameKind(IntEnum):
    SDP = 1            # an SDP message (header + data) travelling by P2P
    NN = 2             # a nearest-neighbour flood (signals, stop, flood fill, boot)
    PEEK = 3           # read a neighbour's memory over a link (NN peek)
    PEEK_REPLY = 4
    POKE = 5           # write a neighbour's memory over a link (NN poke)
    POKE_REPLY = 6
    COUNT = 7          # P2P core-state count request (CMD_COUNT, legacy SIG count)
    COUNT_REPLY = 8
    MC = 9             # tick-engine messages between workers (multicast deliveries, tables)
    PING = 10          # liveness probe: ignored by the receiver


Frame = Struct(
    "kind" / Int8ul,
    "link" / Int8ul,       # arrival link at the receiver; 0xFF = not over a link
    "src_x" / Int8ul,
    "src_y" / Int8ul,
    "dst_x" / Int8ul,
    "dst_y" / Int8ul,
    "hops" / Int16ul,
    "to" / Int16ul,        # index of the receiving chip; TO_WORKER: the worker itself
    "payload" / GreedyBytes,
)
FRAME_HDR = 10
TO_WORKER = 0xFFFF
MAX_HOPS = 32
MAX_BACKLOG = 4096          # frames queued per worker for a full inbox
START_GRACE = 10.0          # s after start-up in which an unseen worker may still be binding
# The same header precompiled for the per-tick path (tested against Frame).
_FRAME_HDR = struct.Struct("<BBBBBBHH")
assert _FRAME_HDR.size == FRAME_HDR


def pack_frame(kind, link, src, dst, hops, to, payload=b""):
    return _FRAME_HDR.pack(kind, link, src[0], src[1], dst[0], dst[1], hops, to) + payload


class RawFrame:
    """A received frame: header fields plus the payload bytes."""
    __slots__ = ("kind", "link", "src_x", "src_y", "dst_x", "dst_y", "hops", "to", "payload")

    def __init__(self, raw, n=None):
        """``raw``: the frame's bytes (or a buffer whose first ``n`` bytes are)."""
        (self.kind, self.link, self.src_x, self.src_y, self.dst_x, self.dst_y,
         self.hops, self.to) = _FRAME_HDR.unpack_from(raw)
        self.payload = bytes(raw[FRAME_HDR:n]) if n is not None else bytes(raw[FRAME_HDR:])


def inbox_path(board_ns, worker):
    """The address of a worker's inbox: a Linux abstract socket name (leading NUL)
    under the board's namespace; the kernel frees it with the process."""
    return f"\0{board_ns}/worker_{worker}"


class Transport:
    """A worker's end of the links to the other workers: its inbox, and sends to
    theirs. A datagram inbox holds only a few frames (Linux queues
    ``net.unix.max_dgram_qlen`` = 10 per socket): frames for a full inbox wait in
    order and :meth:`flush` (the worker's loop) sends them on."""

    def __init__(self, board_ns, me, n_workers):
        self.me = me
        self.paths = {w: inbox_path(board_ns, w) for w in range(n_workers) if w != me}
        self.backlog = {w: deque() for w in self.paths}
        self.dead = set()
        # a worker not yet heard of may still be starting (its inbox not bound yet):
        # frames for it wait, and only one that was there once is dead when refused
        self.seen = set()
        self.started = time.monotonic()
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(inbox_path(board_ns, me))
        self.sock.setblocking(False)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self._rbuf = bytearray(1 << 20)
        self._rview = memoryview(self._rbuf)

    def fileno(self):
        return self.sock.fileno()

    def close(self):
        self.sock.close()

    def send(self, w, frame):
        """Send ``frame`` to worker ``w``; False if that worker is gone."""
        if w in self.dead:
            return False
        q = self.backlog[w]
        if q:                                   # keep the order behind queued frames
            if len(q) >= MAX_BACKLOG:
                return False
            q.append(frame)
            return True
        try:
            self.sock.sendto(frame, self.paths[w])
        except BlockingIOError:
            q.append(frame)                     # alive and draining: the loop flushes it
        except OSError:
            if self._starting(w):
                q.append(frame)
                return True
            self.dead.add(w)
            return False
        self.seen.add(w)
        return True

    def _starting(self, w):
        """Might ``w`` still be binding its inbox (never seen, board just started)?"""
        return w not in self.seen and time.monotonic() - self.started < START_GRACE

    @property
    def pending(self):
        return any(self.backlog.values())

    def flush(self):
        for w, q in self.backlog.items():
            while q:
                try:
                    self.sock.sendto(q[0], self.paths[w])
                except BlockingIOError:
                    break
                except OSError:
                    if self._starting(w):
                        break
                    self.dead.add(w)            # the worker died: its frames are lost
                    q.clear()
                    break
                self.seen.add(w)
                q.popleft()

    def alive(self, w):
        """Is worker ``w`` still there? (A refused probe: its process is gone.)"""
        if w in self.dead:
            return False
        try:
            self.sock.sendto(pack_frame(FrameKind.PING, 0xFF, (0, 0), (0, 0), 0, TO_WORKER),
                             self.paths[w])
        except BlockingIOError:
            return True
        except OSError:
            if self._starting(w):
                return True
            self.dead.add(w)
            return False
        self.seen.add(w)
        return True

    def recv(self):
        """-> :class:`RawFrame`, or None when the inbox is empty."""
        try:
            # into a buffer kept for it: recv(1 MiB) would allocate a MiB per call
            n = self.sock.recv_into(self._rbuf)
        except BlockingIOError:
            return None
        if n < FRAME_HDR:
            return None
        return RawFrame(self._rview, n)


class ChipPort:
    """One chip's links, as the chip sees them (``chip.fabric``)."""

    def __init__(self, worker, me):
        self.worker = worker
        m = worker.machine
        self.me = me
        self.links = m.links[me]
        self.neighbour = {l: m.neighbour(me, l) for l in self.links}

    def send_link(self, link, kind, payload, dst=(0, 0), src=None, hops=0):
        """Send a frame out on ``link``; False if the link is absent or down."""
        n = self.neighbour.get(link)
        if n is None:
            return False
        return self.worker.deliver(n, pack_frame(kind, (link + 3) % 6, src or self.me, dst, hops,
                                                 self.worker.machine.index(n), payload))
