"""The spike injector (FEC ``reverse_iptag_multicast_source.c`` in live mode).

EIEIO data packets reach the core on SDP port 1: wrapped in SDP and sent to
board:17893 (spinnman / sPyNNaker 7.x, protocols §5.5), or raw on a reverse
IP tag's UDP port, which SC&MP wraps for us. Each event becomes one MC packet
(key rules: :func:`spinn_emu.protocol.eieio.injector_mc_packets`) sent at the
core's next tick. Timestamped KEY_PAYLOAD packets are held until their tick
and dropped if already late. EIEIO commands are ignored.
"""
from spinn_emu.core.tick_kernel import TickKernel
from spinn_emu.protocol.eieio import EieioData, decode_eieio, injector_mc_packets
from spinn_emu.protocol.errors import ProtocolError
from spinn_emu.protocol.live_io import (INJECTOR_CONFIG_REGION, INJECTOR_PROVENANCE_REGION,
                                        INJECTOR_SYSTEM_REGION, parse_injector_config)

INJECTION_PORT = 1          # FEC INPUT_BUFFERING_SDP_PORT
MAX_PENDING = 65536


class SpikeInjector(TickKernel):
    name = "injector"

    def initialise(self):
        self.load_system_region(INJECTOR_SYSTEM_REGION)
        self.cfg = self.parse_region(INJECTOR_CONFIG_REGION, parse_injector_config)
        self.check_output_region(INJECTOR_PROVENANCE_REGION, "provenance region")
        self.pending = []                 # [(due tick or None, key, payload or None)]
        self.received = self.sent = self.late = self.bad = self.overflow = 0
        self.now = None
        self.core.log(f"injector: prefix 0x{self.cfg.prefix:08x} "
                      f"({'upper' if self.cfg.prefix_type else 'lower'}), "
                      f"check_keys {self.cfg.check_keys}\n")

    def on_sdp(self, msg):
        if msg.dest_port != INJECTION_PORT:
            return
        try:
            pkt = decode_eieio(msg.data)
        except ProtocolError:
            self.bad += 1
            return
        if not isinstance(pkt, EieioData) or not self.cfg.has_key:
            return
        c = self.cfg
        due = pkt.payload_prefix if pkt.timestamp and pkt.payload_prefix is not None else None
        events = injector_mc_packets(pkt, apply_prefix=bool(c.apply_prefix), prefix=c.prefix,
                                     prefix_upper=bool(c.prefix_type),
                                     check_keys=bool(c.check_keys), key_space=c.key_space,
                                     mask=c.mask)
        self.received += len(pkt.keys)
        for k, p in events:
            if len(self.pending) >= MAX_PENDING:
                self.overflow += 1
                continue
            self.pending.append((due, k, p))

    def tick(self, t, out):
        self.now = t
        if not self.pending:
            return
        keep, keys, pls, pkeys = [], [], [], []
        for due, k, p in self.pending:
            if due is not None and due > t:
                keep.append((due, k, p))
            elif due is not None and due < t:
                self.late += 1
            elif p is None:
                keys.append(k)
            else:
                pkeys.append(k)
                pls.append(p)
        self.pending = keep
        if keys:
            out.send(keys)
        if pkeys:
            out.send(pkeys, pls)
        self.sent += len(keys) + len(pkeys)

    def end_tick(self, t):
        pass

    def pause(self, t):
        self.write_provenance(INJECTOR_PROVENANCE_REGION,
                              [self.received, self.sent, self.late, self.bad, self.overflow])
