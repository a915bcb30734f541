"""Live spikes to and from a running network, by population and neuron index.

``LiveConnection(host, mapping)`` binds a UDP socket, points the mapping's live
output tag at it and gives every injector population a reverse IP tag (its
``port``, or one chosen from :data:`FIRST_PORT`), so that:

* :meth:`LiveConnection.send` (population, neuron ids) sends one raw EIEIO packet
  of 16-bit ids to the injector's port -- what any UDP client can do
  (docs/live_io.md);
* :meth:`LiveConnection.send_at` sends ids to be injected at a given tick: a
  timestamped EIEIO packet (32-bit keys, the tick as payload prefix) wrapped in SDP
  to the board's 17893, as spinnman sends EIEIO (the injector holds it until that
  tick and counts it late if it is past);
* :meth:`LiveConnection.receive` returns the output spikes that arrived as
  ``(population, neuron, tick)`` tuples; iterating over the connection yields
  them as they come; :meth:`LiveConnection.on_spikes` registers a callback run by
  a background thread for each batch (several live populations at once).

Only UDP: the keys are decoded with what the mapping allocated, as sPyNNaker's
live connections use its database.
"""
import json
import socket
import struct
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from spinn_emu.consts import PORT_ETH, SCP_PORT
from spinn_emu.protocol.eieio import EieioData, EieioType, decode_eieio, encode_eieio_data
from spinn_emu.protocol.sdp import SdpMessage, encode_udp
from spinn_emu.protocol.fixed_encoding import s1615
from spinn_emu.protocol.errors import ProtocolError
from host_tools import controller as ctl
from host_tools.mapping.partition import RATES_SUFFIX
from host_tools.transport import ScpConnection

FIRST_PORT = 12345          # reverse IP tag ports given to injectors without a port
FIRST_REVERSE_TAG = 2       # tags 2.. for injectors (tag 1: the live output)
MAX_IDS_PER_PACKET = 127    # 16-bit ids in one EIEIO data packet (256-byte SDP limit)
MAX_RATE_CHANGES_PER_PACKET = 31   # (32-bit key, 32-bit payload) pairs in one
MAX_TIMED_IDS_PER_PACKET = 62      # 32-bit ids after the header and the timestamp
INJECTION_SDP_PORT = 1             # FEC INPUT_BUFFERING_SDP_PORT
DEFAULT_HEADER = 0x38              # sPyNNaker's live output: KEY_32, D and T (protocols §5)


@dataclass
class LiveEndpoints:
    """What a live client needs of a loaded network (``spinn_host load`` writes it as
    JSON): the output tag, each live output slice's key block and each injector's
    reverse-IP-tag port, tag and core."""
    live_tag: int = None
    outputs: list = field(default_factory=list)    # [label, key, mask, colour bits, lo]
    injectors: dict = field(default_factory=dict)  # label -> [port, tag, size, [x, y, p]]

    @classmethod
    def of(cls, mapping):
        """The endpoints of ``mapping``; injectors without a port get one from
        FIRST_PORT on."""
        ep = cls(mapping.live_tag if mapping.gatherer is not None else None)
        used = {p.port for p in mapping.network.populations if p.port}
        nxt = FIRST_PORT
        injectors = [s for s in mapping.slices if s.pop.model == "injector"]
        for k, s in enumerate(injectors):
            port = s.pop.port
            if port is None:
                while nxt in used:
                    nxt += 1
                port, nxt = nxt, nxt + 1
            (x, y), p = mapping.where(s)
            ep.injectors[s.pop.label] = [port, FIRST_REVERSE_TAG + k, s.pop.size, [x, y, p]]
        for s in mapping.slices:
            if s.pop.live_output:
                key, mask, colour = mapping.keys[s.index]
                ep.outputs.append([s.pop.label, key, mask, colour, s.lo])
        return ep

    def set_reverse_tags(self, conn):
        """Point each injector's port at its core (then any UDP client can inject)."""
        for port, tag, _size, (x, y, p) in self.injectors.values():
            ctl.reverse_iptag_set(conn, tag, port, x, y, p)

    def save(self, path):
        with open(path, "w") as f:
            json.dump({"live_tag": self.live_tag, "outputs": self.outputs,
                       "injectors": self.injectors}, f, indent=1)

    @classmethod
    def load(cls, path):
        with open(path) as f:
            d = json.load(f)
        return cls(d["live_tag"], d["outputs"], d["injectors"])


class LiveConnection:
    def __init__(self, host, mapping, conn=None, listen_host="127.0.0.1", set_tags=True):
        """``mapping``: a Mapping or its LiveEndpoints. With ``set_tags`` the output tag
        is pointed at this connection's socket and the injectors' reverse tags are set
        (over ``conn``, or a connection of its own)."""
        self.host = host
        ep = mapping if isinstance(mapping, LiveEndpoints) else LiveEndpoints.of(mapping)
        self.endpoints = ep
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((listen_host, 0))
        self.sock.settimeout(0.1)
        self.ports = {lab: v[0] for lab, v in ep.injectors.items()}
        self._sizes = {lab: v[2] for lab, v in ep.injectors.items()}
        if set_tags:
            own = conn is None
            conn = conn or ScpConnection(host)
            try:
                if ep.live_tag is not None:
                    ctl.iptag_set(conn, ep.live_tag, listen_host, self.sock.getsockname()[1],
                                  strip=True)
                ep.set_reverse_tags(conn)
            finally:
                if own:
                    conn.close()
        # key block -> (population, first neuron, colour bits, mask)
        self._decode = {key & mask: (lab, lo, colour, mask)
                        for lab, key, mask, colour, lo in ep.outputs}
        self._mask = ep.outputs[0][2] if ep.outputs else 0
        self.labels = list(dict.fromkeys(lab for lab, *_ in ep.outputs))
        self._blocks = [((lab, lo, colour, mask), key & mask)
                        for lab, key, mask, colour, lo in ep.outputs]
        self._callbacks = []
        self._thread = None
        self._stop = threading.Event()
        self.dropped = 0                     # packets that were not output spikes

    # --- in -----------------------------------------------------------------------
    def _injector_ids(self, population, ids):
        """(reverse-tag port, ids as ints) after checking both."""
        port = self.ports.get(population)
        if port is None:
            raise KeyError(f"{population!r} is not a live injector of this network "
                           f"(injectors: {', '.join(self.ports) or 'none'})")
        ids = [int(i) for i in ids]
        size = self._sizes[population]
        bad = [i for i in ids if not 0 <= i < size]
        if bad:
            raise ValueError(f"{population}: neuron {bad[0]} outside 0..{size - 1}")
        return port, ids

    def send(self, population, ids):
        """Inject neuron ``ids`` of injector ``population`` now (one EIEIO packet of
        16-bit ids per 127)."""
        port, ids = self._injector_ids(population, ids)
        for a in range(0, len(ids), MAX_IDS_PER_PACKET):
            chunk = ids[a:a + MAX_IDS_PER_PACKET]
            self.sock.sendto(struct.pack(f"<BB{len(chunk)}H", len(chunk), 0, *chunk),
                             (self.host, port))

    def send_at(self, population, tick, ids):
        """Inject neuron ``ids`` of injector ``population`` at board tick ``tick``."""
        _port, ids = self._injector_ids(population, ids)
        x, y, p = self.endpoints.injectors[population][3]
        for a in range(0, len(ids), MAX_TIMED_IDS_PER_PACKET):
            msg = EieioData(EieioType.KEY_32_BIT, tuple(ids[a:a + MAX_TIMED_IDS_PER_PACKET]),
                            payload_prefix=int(tick) & 0xFFFFFFFF, timestamp=True)
            sdp = SdpMessage(0x07, 0, (INJECTION_SDP_PORT << 5) | p, PORT_ETH, x, y, 0, 0,
                             encode_eieio_data(msg))
            self.sock.sendto(encode_udp(sdp), (self.host, SCP_PORT))

    def set_rates(self, population, rates):
        """Change the rates of Poisson ``population`` (``live_rates = true``) now:
        ``rates`` {source id: Hz}. One EIEIO KEY_PAYLOAD_32 packet per 31 changes to its
        rate-control injector, which sends each as an MC packet whose payload is the
        rate in s16.15 (sPyNNaker's live Poisson control, chip-and-kernels §5)."""
        label = population + RATES_SUFFIX
        port = self.ports.get(label)
        if port is None:
            raise KeyError(f"{population!r} is not a Poisson population with live_rates")
        items = sorted((int(i), float(r)) for i, r in dict(rates).items())
        bad = [i for i, _ in items if not 0 <= i < self._sizes[label]]
        if bad:
            raise ValueError(f"{population}: source {bad[0]} outside 0..{self._sizes[label] - 1}")
        for a in range(0, len(items), MAX_RATE_CHANGES_PER_PACKET):
            chunk = items[a:a + MAX_RATE_CHANGES_PER_PACKET]
            msg = EieioData(EieioType.KEY_PAYLOAD_32_BIT, tuple(i for i, _ in chunk),
                            tuple(s1615(r) & 0xFFFFFFFF for _, r in chunk))
            self.sock.sendto(encode_eieio_data(msg), (self.host, port))

    # --- out ----------------------------------------------------------------------
    def _spikes(self, raw):
        try:
            msg = decode_eieio(raw)
        except ProtocolError:
            self.dropped += 1
            return []
        out = []
        t = getattr(msg, "payload_prefix", None)
        for key in getattr(msg, "keys", ()):
            hit = self._decode.get(key & self._mask)
            if hit is None:
                self.dropped += 1
                continue
            label, lo, colour, mask = hit
            out.append((label, lo + ((key & ~mask & 0xFFFFFFFF) >> colour), t))
        return out

    def receive(self, timeout=0.1):
        """The output spikes that arrive within ``timeout`` s (at least one packet's
        worth if any comes), as [(population, neuron, tick)]."""
        out = []
        end = time.monotonic() + timeout
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return out
            self.sock.settimeout(left)
            try:
                raw = self.sock.recv(2048)
            except (socket.timeout, BlockingIOError):
                return out
            out += self._spikes(raw)
            self.sock.settimeout(0)
            try:
                while True:
                    out += self._spikes(self.sock.recv(2048))
            except (BlockingIOError, socket.timeout):
                return out

    def receive_arrays(self, timeout=0.0):
        """The output spikes that arrived (waiting up to ``timeout`` s for the first
        packet) as numpy arrays (population index into ``self.labels``, neuron,
        tick): sPyNNaker's default packets are decoded without a per-key loop."""
        raws = []
        self.sock.settimeout(timeout if timeout > 0 else 0)
        try:
            raws.append(self.sock.recv(2048))
            self.sock.settimeout(0)
            while True:
                raws.append(self.sock.recv(2048))
        except (BlockingIOError, socket.timeout):
            pass
        keys, ticks, slow = [], [], []
        for raw in raws:
            n = raw[0] if raw else 0
            if len(raw) == 6 + 4 * n and raw[1] == DEFAULT_HEADER:
                keys.append(np.frombuffer(raw, "<u4", n, 6))
                ticks.append(np.full(n, int.from_bytes(raw[2:6], "little"), np.int64))
            else:
                slow += self._spikes(raw)
        pop = np.zeros(0, np.int64)
        nrn = np.zeros(0, np.int64)
        tick = np.zeros(0, np.int64)
        if keys:
            k = np.concatenate(keys).astype(np.int64)
            t = np.concatenate(ticks)
            pop = np.full(len(k), -1, np.int64)
            nrn = np.zeros(len(k), np.int64)
            for (label, lo, colour, mask), block in self._blocks:
                hit = (k & mask) == block
                pop[hit] = self.labels.index(label)
                nrn[hit] = lo + ((k[hit] & (~mask & 0xFFFFFFFF)) >> colour)
            good = pop >= 0
            self.dropped += int((~good).sum())
            pop, nrn, tick = pop[good], nrn[good], t[good]
        if slow:
            pop = np.concatenate([pop, [self.labels.index(a) for a, _, _ in slow]])
            nrn = np.concatenate([nrn, [b for _, b, _ in slow]])
            tick = np.concatenate([tick, [c if c is not None else -1 for _, _, c in slow]])
        return pop.astype(np.int64), nrn.astype(np.int64), tick.astype(np.int64)

    def __iter__(self):
        while not self._stop.is_set():
            yield from self.receive(0.1)

    def on_spikes(self, callback):
        """Call ``callback([(population, neuron, tick), ...])`` from a background
        thread for every batch of output spikes until :meth:`close`."""
        self._callbacks.append(callback)
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, daemon=True)
            self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            batch = self.receive(0.05)
            if batch:
                for cb in self._callbacks:
                    cb(batch)

    def close(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(1.0)
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
