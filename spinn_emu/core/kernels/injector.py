"""The spike injector (FEC ``reverse_iptag_multicast_source.c`` in live mode).

EIEIO data packets reach the core on SDP port 1: wrapped in SDP and sent to
board:17893 (spinnman / sPyNNaker 7.x, protocols §5.5), or raw on a reverse
IP tag's UDP port, which SC&MP wraps for us. Each event becomes one MC packet
(key rules: :func:`spinn_emu.protocol.eieio.injector_mc_packets`) sent at the
core's next tick. Timestamped KEY_PAYLOAD packets are held until their tick
and dropped if already late. EIEIO commands are ignored.

As FEC 7.4.1's ``reverse_iptag_multicast_source`` binary (sPyNNaker's SpikeSourceArray
and SpikeInjector; docs/spynnaker.md) it also plays the buffered sending region: a
non-zero ``buffer_region_size`` in the 13-word configuration means the host wrote
timestamped EIEIO messages into SEND_BUFFER (region 3), each sent at its tick.

The events waiting for their tick are a flat queue (``queue``: due tick or -1, key,
payload or -1, in arrival order; ``qsc``: counters), taken by the compiled
:func:`injector_tick`, which the core's batch runs with the other compiled cores
(:mod:`spinn_emu.core.batch`) or, for an FEC binary, :meth:`SpikeInjector.tick`.
"""
import numpy as np
from numba import njit

from spinn_emu.core.tick_kernel import TickKernel
from spinn_emu.protocol.eieio import (EieioData, decode_eieio, injector_mc_packets,
                                      split_eieio_stream)
from spinn_emu.protocol.errors import ProtocolError
from spinn_emu.protocol.live_io import (INJECTOR_CONFIG_REGION, INJECTOR_PROVENANCE_REGION,
                                        INJECTOR_SYSTEM_REGION, parse_injector_config)

INJECTION_PORT = 1          # FEC INPUT_BUFFERING_SDP_PORT
MAX_PENDING = 65536
#: FEC 7.4.1 struct config: word 7 buffer_region_size (0: live input only)
FEC_CONFIG_WORDS = 13
FEC_BUFFER_REGION_SIZE_WORD = 7
SEND_BUFFER_REGION = 3
#: FEC simulation provenance words before the source's own (provenance_data.h)
FEC_SIM_PROVENANCE_WORDS = 6
# qsc: the queue's counters
Q_N, Q_SENT, Q_LATE, Q_OVERFLOW = range(4)
N_QSC = 4


@njit(cache=True)
def injector_tick(t, queue, qsc, out_keys, out_payloads, out_flags, pos):
    """The queued events due at tick ``t`` (undated, or dated ``t``) as MC packets from
    ``out_*[pos]`` on: first those without a payload, then those with one, each in
    arrival order (as the FEC core sends them: one pass per kind); dated ones already
    past are late and dropped, later ones stay queued. Returns the new ``pos``."""
    n = qsc[Q_N]
    for kind in range(2):                       # 0: no payload, 1: with one
        for i in range(n):
            due = queue[i, 0]
            if (due < 0 or due == t) and (queue[i, 2] >= 0) == (kind == 1):
                out_keys[pos] = np.uint32(queue[i, 1])
                out_payloads[pos] = np.uint32(queue[i, 2]) if kind else np.uint32(0)
                out_flags[pos] = kind
                pos += 1
                qsc[Q_SENT] += 1
    keep = 0
    for i in range(n):
        due = queue[i, 0]
        if due > t:
            if keep != i:
                queue[keep, 0] = due
                queue[keep, 1] = queue[i, 1]
                queue[keep, 2] = queue[i, 2]
            keep += 1
        elif 0 <= due < t:
            qsc[Q_LATE] += 1
    qsc[Q_N] = keep
    return pos


class SpikeInjector(TickKernel):
    name = "injector"

    def initialise(self):
        self.load_system_region(INJECTOR_SYSTEM_REGION)
        self.cfg = self.parse_region(INJECTOR_CONFIG_REGION, parse_injector_config)
        self.check_output_region(INJECTOR_PROVENANCE_REGION, "provenance region")
        self.queue = np.zeros((MAX_PENDING, 3), np.int64)   # see the module doc
        self.qsc = np.zeros(N_QSC, np.int64)
        injector_tick(0, np.zeros((1, 3), np.int64), np.zeros(N_QSC, np.int64),   # load it now
                      np.zeros(1, np.uint32), np.zeros(1, np.uint32), np.zeros(1, np.uint8), 0)
        self.received = self.sent = self.late = self.bad = 0
        self.now = None
        self.fec = bool(getattr(self.core, "binary", None))
        self.send_buffer_loaded = not self.fec
        self.sched_due = ()                 # the send buffer's schedule (FEC binaries)
        self.sched_next = 0
        self.core.log(f"injector: prefix 0x{self.cfg.prefix:08x} "
                      f"({'upper' if self.cfg.prefix_type else 'lower'}), "
                      f"check_keys {self.cfg.check_keys}\n")
        self._initialised = True             # (batch_kind: the batch may take it now)

    def _load_send_buffer(self):
        """The host's buffered messages (SpikeSourceArray). FEC's buffer manager writes
        them after the cores reached their sync state (``load_initial_buffers``, before
        every run, from the region's start), so they are read at the first tick of each
        run; messages for ticks already run (a buffer not rewritten) are skipped."""
        import numpy as np
        self.send_buffer_loaded = True
        start = self.now
        raw = self.region_bytes(INJECTOR_CONFIG_REGION)
        words = np.frombuffer(raw[:4 * FEC_CONFIG_WORDS].ljust(4 * FEC_CONFIG_WORDS, b"\0"),
                              "<u4")
        size = int(words[FEC_BUFFER_REGION_SIZE_WORD])
        if size == 0:
            return
        desc = self.region_table()[SEND_BUFFER_REGION]
        if not desc.used:
            raise self._error(f"buffer_region_size {size} but region {SEND_BUFFER_REGION} "
                              "has no pointer")
        mem = self.core.chip.mem
        n = 65536                         # the region is sized for the longest run: read
        while True:                       # more only while the messages run on
            ended = []
            pkts = split_eieio_stream(mem.read(desc.pointer, min(n, size)), ended)
            if ended[0] or n >= size:
                break
            n *= 4
        # the run's schedule as sorted arrays (due tick, key, payload), sent by slices
        dues, keys, pls = [], [], []
        c = self.cfg
        for pkt in pkts:
            due = pkt.payload_prefix if pkt.timestamp and pkt.payload_prefix is not None else start
            if due < start or not c.has_key:
                continue
            for k, pl in injector_mc_packets(
                    pkt, apply_prefix=bool(c.apply_prefix), prefix=c.prefix,
                    prefix_upper=bool(c.prefix_type), check_keys=bool(c.check_keys),
                    key_space=c.key_space, mask=c.mask):
                dues.append(due)
                keys.append(k)
                pls.append(-1 if pl is None else pl)
            self.received += len(pkt.keys)
        order = np.argsort(np.asarray(dues, np.int64), kind="stable")
        self.sched_due = np.asarray(dues, np.int64)[order]
        self.sched_key = np.asarray(keys, np.uint32)[order]
        self.sched_pl = np.asarray(pls, np.int64)[order]
        self.sched_next = 0
        self.core.log(f"reverse_iptag_multicast_source: {len(dues)} buffered events "
                      f"from tick {start}\n")

    def _send_scheduled(self, t, out):
        """The buffered events due at tick ``t`` (in buffer order), as the C sends them."""
        import numpy as np
        due = self.sched_due
        a = self.sched_next
        if a >= due.size:
            return
        lo = int(np.searchsorted(due, t, "left"))
        hi = int(np.searchsorted(due, t, "right"))
        self.late += max(0, lo - a)
        self.sched_next = hi
        if hi <= max(a, lo):
            return
        sl = slice(max(a, lo), hi)
        keys, pls = self.sched_key[sl], self.sched_pl[sl]
        plain = pls < 0
        if plain.all():
            out.send(keys.copy())
        else:
            out.send(keys[plain].copy())
            out.send(keys[~plain].copy(), pls[~plain].astype(np.uint32))
        self.sent += hi - max(a, lo)

    def on_sdp(self, msg):
        if msg.dest_port != INJECTION_PORT:
            return
        try:
            pkt = decode_eieio(msg.data)
        except ProtocolError:
            self.bad += 1
            return
        if isinstance(pkt, EieioData):
            self._accept(pkt)

    def _accept(self, pkt):
        if not self.cfg.has_key:
            return
        c = self.cfg
        due = pkt.payload_prefix if pkt.timestamp and pkt.payload_prefix is not None else None
        events = injector_mc_packets(pkt, apply_prefix=bool(c.apply_prefix), prefix=c.prefix,
                                     prefix_upper=bool(c.prefix_type),
                                     check_keys=bool(c.check_keys), key_space=c.key_space,
                                     mask=c.mask)
        self.received += len(pkt.keys)
        n = int(self.qsc[Q_N])
        m = min(len(events), MAX_PENDING - n)
        self.qsc[Q_OVERFLOW] += len(events) - m
        if m <= 0:
            return
        q = self.queue[n:n + m]
        q[:, 0] = -1 if due is None else due
        q[:, 1] = [k for k, _ in events[:m]]
        q[:, 2] = [-1 if p is None else p for _, p in events[:m]]
        self.qsc[Q_N] = n + m

    def run_started(self):
        if self.fec:
            self.send_buffer_loaded = False     # read the (rewritten) send buffer again

    #: the batch runs a live injector's tick (an FEC binary's send buffer: Python)
    batch_fields = ("qsc", "queue")

    def rebound(self):
        pass

    def tick(self, t, out):
        self.now = t
        if not self.send_buffer_loaded:
            self._load_send_buffer()
        if len(self.sched_due):
            self._send_scheduled(t, out)
        if not self.qsc[Q_N]:
            return
        n = int(self.qsc[Q_N])
        keys, pls, flags = (np.empty(n, np.uint32), np.empty(n, np.uint32),
                            np.empty(n, np.uint8))
        n = injector_tick(t, self.queue, self.qsc, keys, pls, flags, 0)
        plain = int(n - flags[:n].sum())
        out.send(keys[:plain])
        out.send(keys[plain:n], pls[plain:n])

    def end_tick(self, t):
        pass

    def pause(self, t):
        sent = self.sent + int(self.qsc[Q_SENT])
        late = self.late + int(self.qsc[Q_LATE])
        ours = [self.received, sent, late, self.bad, int(self.qsc[Q_OVERFLOW])]
        if self.fec:     # FEC: simulation provenance, then received, sent, incorrect keys,
            ours = ([0] * FEC_SIM_PROVENANCE_WORDS   # incorrect packets, late packets
                    + [self.received, sent, 0, self.bad, late])
        self.write_provenance(INJECTOR_PROVENANCE_REGION, ours)
