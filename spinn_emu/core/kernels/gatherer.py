"""The live packet gatherer (FEC ``live_packet_gather.c``).

Multicast packets routed to this core during tick T are packed into EIEIO
data packets at the end of the tick and sent as SDP (flags 0x07, tag =
``sdp_tag``, dest port/cpu 0xFF, source port 3) to the Ethernet chip, which
sends them out through that IP tag; with a stripping tag the host receives
raw EIEIO (protocols §5.6). sPyNNaker's default is header 0x38nn: KEY_32,
payload prefix = the timestamp T, then the keys.

A gatherer of the default packets without key translation is one of the batch's
compiled cores (:mod:`spinn_emu.core.batch`): its deliveries go into a flat buffer
(``gkeys``, with each key's tick in ``gticks``; ``gsc``: counters) by
:func:`gatherer_receive`, and :meth:`LivePacketGatherer.flush` sends them, a tick's
keys at a time, after each compiled call (which may run several fast ticks).
"""
import numpy as np
from numba import njit

from spinn_emu.consts import PORT_ETH
from spinn_emu.core.tick_kernel import TickKernel
from spinn_emu.protocol.eieio import (LPG_MAX_KEYS, EieioData, EieioType, encode_eieio_data,
                                      encode_key32_timestamp_packets, max_events)
from spinn_emu.protocol.live_io import (GATHERER_CONFIG_REGION, GATHERER_PROVENANCE_REGION,
                                        GATHERER_SYSTEM_REGION, parse_gatherer_config)
from spinn_emu.protocol.sdp import SdpMessage

from .deliveries import as_rows

LPG_SDP_PORT = 3
#: FEC 7.4.1 config: word 13 translated_key_right_shift, 14 n_translation_entries
FEC_TRANSLATION_WORD = 14
#: keys the compiled gatherer holds between flushes; a compiled call of several ticks
#: stops once it is half full (batch_run), so only a single tick delivering more than
#: half of it to one gatherer loses keys (counted as dropped)
GATHER_CAPACITY = 1 << 18
# gsc: the buffer's counters
G_N, G_LOST = range(2)
N_GSC = 2


@njit(cache=True)
def gatherer_receive(t, rows, order, core, gsc, gkeys, gticks):
    """Tick ``t``'s deliveries to core ``core`` (``rows[order[i]]``, :mod:`.deliveries`):
    their keys into the buffer (the ones beyond its capacity are lost, counted)."""
    n = gsc[G_N]
    lost = 0
    for i in range(order.shape[0]):
        d = order[i]
        if not (rows[d, 3] >> core) & 1:
            continue
        if n == gkeys.shape[0]:
            lost += 1
            continue
        gkeys[n] = np.uint32(rows[d, 1])
        gticks[n] = np.uint32(t & 0xFFFFFFFF)
        n += 1
    gsc[G_N] = n
    gsc[G_LOST] += lost


@njit(cache=True)
def _pack_default(keys, key_mask, key_shift, timestamp, max_keys, out, ends):
    """sPyNNaker's default packets (0x38nn: count, 0x38, u32 timestamp, u32 keys, at
    most ``max_keys`` each, the same bytes as
    :func:`spinn_emu.protocol.eieio.encode_key32_timestamp_packets`) of
    ``(keys & key_mask) >> key_shift``, written one after another into ``out``;
    packet i ends at ``ends[i]``. Returns the number of packets."""
    n = keys.shape[0]
    o = 0
    m = 0
    for a in range(0, n, max_keys):
        b = min(n, a + max_keys)
        out[o] = b - a
        out[o + 1] = 0x38
        for i in range(4):
            out[o + 2 + i] = (timestamp >> (8 * i)) & 0xFF
        o += 6
        for j in range(a, b):
            k = (np.int64(keys[j]) & key_mask) >> key_shift
            for i in range(4):
                out[o + i] = (k >> (8 * i)) & 0xFF
            o += 4
        ends[m] = o
        m += 1
    return m


@njit(cache=True)
def gatherer_pack(gsc, gkeys, gticks, key_mask, key_shift, max_keys, out, ends, ticks):
    """The buffer's keys as the default packets of each tick in turn (what
    :func:`_pack_default` makes of one tick's keys), packet i ending at ``ends[i]``
    with its tick in ``ticks[i]``; the buffer is emptied. Returns the packets."""
    n = gsc[G_N]
    gsc[G_N] = 0
    o = 0
    m = 0
    a = 0
    while a < n:
        t = gticks[a]
        b = a + 1
        while b < n and gticks[b] == t:
            b += 1
        k = _pack_default(gkeys[a:b], key_mask, key_shift, t, max_keys, out[o:], ends[m:])
        for i in range(m, m + k):
            ends[i] += o
            ticks[i] = t
        o = ends[m + k - 1]
        m += k
        a = b
    return m


class LivePacketGatherer(TickKernel):
    name = "gatherer"
    fec = False              # an FEC live_packet_gather binary (docs/spynnaker.md)
    translation = None       # its key translation table: (entries, right shift)
    #: the default packets' buffer (module doc), in the batch when :attr:`compiled`
    batch_fields = ("gsc", "gkeys", "gticks")
    #: flush's packing room (each gatherer's own, made and grown as a flush needs it)
    pack_ends = pack_ticks = np.zeros(0, np.int64)
    pack_out = np.zeros(0, np.uint8)
    sdp_header = None        # its packets' SDP header, made at the first flush

    def initialise(self):
        self.load_system_region(GATHERER_SYSTEM_REGION)
        self.cfg = self.parse_region(GATHERER_CONFIG_REGION, parse_gatherer_config)
        self.check_output_region(GATHERER_PROVENANCE_REGION, "provenance region")
        self.keys, self.pls = [], []
        self.n_events = self.n_packets = self.dropped = 0
        c = self.cfg
        self.default = (c.packet_type == EieioType.KEY_32_BIT and c.payload_timestamp
                        and c.payload_apply_prefix and not c.apply_prefix)
        self.fec = bool(getattr(self.core, "binary", None))
        self.translation = None
        if self.fec:
            self._load_translation()
        self.gsc = np.zeros(N_GSC, np.int64)
        self.gkeys = np.zeros(GATHER_CAPACITY if self.compiled else 1, np.uint32)
        self.gticks = np.zeros(self.gkeys.size, np.uint32)
        self.sdp_header = None
        # load the compiled calls now (numba's cache), not in a real-time run's tick
        _pack_default(np.zeros(1, np.uint32), 0xFFFFFFFF, 0, 0, LPG_MAX_KEYS,
                      np.zeros(10, np.uint8), np.zeros(1, np.int64))
        z64, z32 = np.zeros(2, np.int64), np.zeros(1, np.uint32)
        gatherer_receive(0, *as_rows([]), z64, z32.copy(), z32.copy())
        gatherer_pack(z64, z32, z32.copy(), 0xFFFFFFFF, 0, LPG_MAX_KEYS, np.zeros(10, np.uint8),
                      z64.copy(), z64.copy())
        self.core.log(f"gatherer: EIEIO type {c.packet_type}, tag {c.sdp_tag}\n")
        self._initialised = True             # (batch_kind: the batch may take it now)

    @property
    def compiled(self):
        """Can the batch run it? (The default packets, no key translation.)"""
        return bool(self.default) and self.translation is None

    def rebound(self):
        pass

    def _load_translation(self):
        """FEC 7.4.1's key translation table (sPyNNaker's live output gives atom ids):
        config words 13 translated_key_right_shift, 14 n_entries, then {key, mask,
        lo_atom} per entry (live_packet_gather.c ``translated_key``)."""
        raw = self.region_bytes(GATHERER_CONFIG_REGION)
        w = np.frombuffer(raw[:len(raw) // 4 * 4], "<u4").astype(np.int64)
        if w.size < FEC_TRANSLATION_WORD + 1:
            return
        n = int(w[FEC_TRANSLATION_WORD])
        table = w[FEC_TRANSLATION_WORD + 1:FEC_TRANSLATION_WORD + 1 + 3 * n]
        if n == 0:
            return
        if table.size != 3 * n:
            raise self._error(f"gatherer config: {n} key translations, "
                              f"{table.size // 3} present")
        self.translation = (table.reshape(n, 3), int(w[FEC_TRANSLATION_WORD - 1]))

    def _translate(self, keys):
        """``translated_key``: an entry's atom id, or the key masked by
        received_key_mask."""
        table, shift = self.translation
        keys = keys.astype(np.int64)
        out = keys & (self.cfg.received_key_mask or 0xFFFFFFFF)
        done = np.zeros(keys.shape, bool)
        for key, mask, lo_atom in table.tolist():
            hit = ~done & ((keys & mask) == key)
            out[hit] = ((keys[hit] & ~mask & 0xFFFFFFFF) >> shift) + lo_atom
            done |= hit
        return (out & 0xFFFFFFFF).astype(np.uint32)

    def receive(self, t, keys, payloads, has_payload):
        if self.compiled:
            gatherer_receive(t, *as_rows(keys), self.gsc, self.gkeys, self.gticks)
            return
        if self.translation is not None:
            keys = self._translate(np.asarray(keys, dtype=np.uint32))
        self.keys.append(keys)
        if not self.default:                    # the default packets carry no payloads
            self.pls.append(np.where(has_payload != 0, payloads, 0).astype(np.uint32))

    def end_tick(self, t):
        if self.compiled:
            self.flush()
            return
        if not self.keys:
            return
        if self.default:
            self._end_tick_default(t, self.keys[0] if len(self.keys) == 1
                                   else np.concatenate(self.keys))
            self.keys = []
            return
        keys = np.concatenate(self.keys)
        pls = np.concatenate(self.pls)
        self.keys, self.pls = [], []
        c = self.cfg
        if c.received_key_mask and self.translation is None:
            keys = keys & np.uint32(c.received_key_mask)
        keys = keys >> np.uint32(c.key_right_shift)
        self.n_events += len(keys)
        packets = self._pack(t, keys, pls >> np.uint32(c.payload_right_shift))
        if c.packets_per_tick and len(packets) > c.packets_per_tick:
            self.dropped += len(packets) - c.packets_per_tick
            packets = packets[:c.packets_per_tick]
        chip = self.core.chip
        dest = c.sdp_dest
        for data in packets:
            chip.route_sdp(SdpMessage(0x07, c.sdp_tag, PORT_ETH, (LPG_SDP_PORT << 5) | self.core.p,
                                      dest >> 8, dest & 0xFF, chip.x, chip.y, data))
            self.n_packets += 1

    def flush(self):
        """Send the buffer's keys (several ticks' after a compiled call of several
        ticks), each tick's as that tick's packets, packed in one compiled call."""
        n = int(self.gsc[G_N])
        lost = int(self.gsc[G_LOST])
        if lost:
            self.gsc[G_LOST] = 0
            self.dropped += -(-lost // LPG_MAX_KEYS)        # in packets, as packets_per_tick
        if not n:
            return
        c = self.cfg
        self.n_events += n
        if n >= self.pack_ends.size:            # (at most a packet per key, and one)
            self.pack_ends = np.empty(2 * n + 1, np.int64)
            self.pack_ticks = np.empty(2 * n + 1, np.int64)
            self.pack_out = np.empty(10 * (2 * n + 1), np.uint8)
        ends, ticks = self.pack_ends, self.pack_ticks
        n_pk = gatherer_pack(self.gsc, self.gkeys, self.gticks, c.received_key_mask or 0xFFFFFFFF,
                             c.key_right_shift, LPG_MAX_KEYS, self.pack_out, ends, ticks)
        if not c.packets_per_tick:
            # routed packed: on the Ethernet chip sent from one compiled call
            self.n_packets += n_pk
            self.core.chip.route_sdp_packed(self._header(), self.pack_out, ends, n_pk)
            return
        # at most packets_per_tick of each tick's packets
        ends = ends[:n_pk].tolist()
        starts = [0] + ends[:-1]
        keep = []
        per = {}
        for i, t in enumerate(ticks[:n_pk].tolist()):
            per[t] = per.get(t, 0) + 1
            if per[t] <= c.packets_per_tick:
                keep.append(i)
        self.dropped += n_pk - len(keep)
        starts, ends = [starts[i] for i in keep], [ends[i] for i in keep]
        self._send(self.pack_out[:ends[-1]].tobytes() if ends else b"", starts, ends)

    def _header(self):
        """The SDP header of this gatherer's packets (made once)."""
        if self.sdp_header is None:
            c = self.cfg
            chip = self.core.chip
            dest = c.sdp_dest
            self.sdp_header = SdpMessage(0x07, c.sdp_tag, PORT_ETH,
                                         (LPG_SDP_PORT << 5) | self.core.p, dest >> 8,
                                         dest & 0xFF, chip.x, chip.y)
        return self.sdp_header

    def _send(self, raw, starts, ends):
        """The packets ``raw[starts[i]:ends[i]]`` as SDP to the Ethernet chip's IP tag,
        routed together (their headers are the same)."""
        self.n_packets += len(ends)
        self.core.chip.route_sdp_many(self._header(), [raw[a:e] for a, e in zip(starts, ends)])

    def _end_tick_default(self, t, keys):
        """The default packets of tick ``t``'s ``keys`` (a gatherer the batch does not
        run: with key translation), packed in one compiled call."""
        c = self.cfg
        n = len(keys)
        self.n_events += n
        n_pk = -(-n // LPG_MAX_KEYS)
        out = np.empty(6 * n_pk + 4 * n, np.uint8)
        ends = np.empty(n_pk, np.int64)
        mask = c.received_key_mask or 0xFFFFFFFF
        if self.translation is not None:
            mask = 0xFFFFFFFF                   # translated (or masked) on reception
        _pack_default(keys, mask, c.key_right_shift, t & 0xFFFFFFFF, LPG_MAX_KEYS, out, ends)
        if c.packets_per_tick and n_pk > c.packets_per_tick:
            self.dropped += n_pk - c.packets_per_tick
            n_pk = c.packets_per_tick
        ends = ends[:n_pk].tolist()
        self._send(out.tobytes(), [0] + ends[:-1], ends)

    def _pack(self, t, keys, pls):
        c = self.cfg
        if self.default:
            return encode_key32_timestamp_packets(keys, t & 0xFFFFFFFF)
        typ = EieioType(c.packet_type)
        with_payload = bool(typ & 1)
        pp = None
        if c.payload_apply_prefix:
            pp = (t if c.payload_timestamp else c.payload_prefix) & (0xFFFFFFFF if typ & 2 else 0xFFFF)
        prefix = c.key_prefix & 0xFFFF if c.apply_prefix else None
        n = max_events(typ, c.apply_prefix, c.payload_apply_prefix)
        kmask = 0xFFFFFFFF if typ & 2 else 0xFFFF
        out = []
        for i in range(0, len(keys), n):
            ks = tuple(int(k) & kmask for k in keys[i:i + n])
            ps = None
            if with_payload:
                ps = tuple((t if c.payload_timestamp and not c.payload_apply_prefix else int(p)) & kmask
                           for p in pls[i:i + n])
            out.append(encode_eieio_data(EieioData(typ, ks, ps, prefix=prefix,
                                                   prefix_upper=bool(c.prefix_type),
                                                   payload_prefix=pp,
                                                   timestamp=bool(c.payload_timestamp))))
        return out

    def pause(self, t):
        if self.fec:     # FEC: simulation provenance, then lpg_provenance_data_t
            self.write_provenance(GATHERER_PROVENANCE_REGION,
                                  [0] * 6 + [self.dropped, 0, self.n_events, self.n_packets])
            return
        self.write_provenance(GATHERER_PROVENANCE_REGION,
                              [self.n_events, self.n_packets, self.dropped])
