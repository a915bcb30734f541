"""On-chip SpiNNaker packets: 40-bit (key only) or 72-bit (key + payload) (protocols §6).

A packet is an 8-bit control byte, a 32-bit key and an optional 32-bit payload
(bits 7:0 control, 39:8 key, 71:40 payload). Control byte (ST
``spinnaker.h`` ``PKT_*``: these are TCR values whose bits 23:16 are the
control byte; SpiNNaker datasheet §5)::

    7:6  type         00 MC, 01 P2P, 10 NN, 11 FR
    5:4  MC/FR: emergency routing (0 normal, 1 first hop, 2 first hop via
              emergency only, 3 second hop); P2P: sequence code;
         NN: bit 5 = T (1 = "direct" peek/poke, PKT_NND), bit 4 = route bit 2
    3:2  MC/P2P/FR: time stamp (2-bit time phase); NN: route bits 1:0
    1    payload present (PKT_PL)
    0    parity: odd parity over the whole 40/72-bit packet

**The byte form is ours.** The hardware never exposes these bits as bytes
(software sees a TCR/RSR word plus key and data registers), so
:func:`encode_packet` defines the fabric's own serialisation: control byte
first, then the key as LE u32, then the payload as LE u32 if bit 1 is set
(5 or 9 bytes). :func:`encode_packet` always sets bits 1 and 0 itself.

Also here: the P2P key helpers (SCAMP ``scamp-p2p.c``: key = ``type << 16 |
addr``) and SCAMP's reserved MC keys. NN keys live in
:mod:`spinn_emu.protocol.nn`.
"""
from dataclasses import dataclass
from enum import IntEnum

from construct import (BitsInteger, BitStruct, ConstructError, Flag, If, Int32ul, Struct,
                       Terminated, this)

from spinn_emu.protocol.errors import ProtocolError


class PktType(IntEnum):
    """Control bits 7:6 (ST ``spinnaker.h`` ``PKT_MC/PKT_P2P/PKT_NN/PKT_FR`` >> 22)."""
    PKT_MC = 0
    PKT_P2P = 1
    PKT_NN = 2
    PKT_FR = 3


PKT_PL_BIT = 0x02               # control bit 1 (TCR PKT_PL = 0x00020000)
PKT_NND_BIT = 0x20              # control bit 5 for NN (TCR PKT_NND = 0x00A00000)

# SCAMP's reserved multicast keys (ST ``scamp.h``).
SCAMP_MC_ROUTING_KEY = 0xFFFF5554
SCAMP_MC_ROUTING_MASK = 0xFFFFFFFE
SCAMP_MC_TIME_SYNC_KEY = 0xFFFF5554
SCAMP_MC_SIGNAL_KEY = 0xFFFF5555

ControlByte = BitStruct(
    "type" / BitsInteger(2),        # 7:6
    "bits_5_4" / BitsInteger(2),    # 5:4 emergency (MC/FR) / seq (P2P) / T + route[2] (NN)
    "bits_3_2" / BitsInteger(2),    # 3:2 time stamp (MC/P2P/FR) / route[1:0] (NN)
    "payload" / Flag,               # 1
    "parity" / Flag,                # 0
)

PacketFormat = Struct(              # our fabric form: control, key LE, [payload LE]
    "control" / ControlByte,
    "key" / Int32ul,
    "payload" / If(this.control.payload, Int32ul),
    Terminated,
)


@dataclass(frozen=True, slots=True)
class Packet:
    """One on-chip packet. ``payload`` is ``None`` for a 40-bit packet.

    ``bits_5_4`` and ``bits_3_2`` are the control fields named by range; use
    the properties (or :func:`mc_packet`, :func:`nn_packet`, ...) for their
    per-type meaning. Parity is not stored: :func:`encode_packet` computes it.
    """
    type: int
    key: int
    payload: int | None = None
    bits_5_4: int = 0
    bits_3_2: int = 0

    @property
    def has_payload(self):
        return self.payload is not None

    @property
    def timestamp(self):
        """MC/P2P/FR time stamp, control bits 3:2."""
        return self.bits_3_2

    @property
    def emergency(self):
        """MC/FR emergency-routing code, control bits 5:4."""
        return self.bits_5_4

    @property
    def seq(self):
        """P2P sequence code, control bits 5:4."""
        return self.bits_5_4

    @property
    def nn_route(self):
        """NN route (link 0-5 on transmit), control bits 4:2."""
        return ((self.bits_5_4 & 1) << 2) | self.bits_3_2

    @property
    def nn_direct(self):
        """NN T bit (control bit 5): 1 = direct peek/poke to the neighbour's router."""
        return bool(self.bits_5_4 & 2)


def mc_packet(key, payload=None, timestamp=0, emergency=0):
    return Packet(PktType.PKT_MC, key, payload, emergency & 3, timestamp & 3)


def p2p_packet(key, payload=None, seq=0, timestamp=0):
    return Packet(PktType.PKT_P2P, key, payload, seq & 3, timestamp & 3)


def nn_packet(key, payload=None, route=0, direct=False):
    """NN packet; ``route`` is the link (0-5) as in SCAMP's TCR ``link << 18``."""
    return Packet(PktType.PKT_NN, key, payload, (2 if direct else 0) | ((route >> 2) & 1),
                  route & 3)


def fr_packet(key, payload=None, timestamp=0, emergency=0):
    return Packet(PktType.PKT_FR, key, payload, emergency & 3, timestamp & 3)


def compute_parity(control, key, payload=None):
    """The parity bit that gives the whole packet odd parity.

    ``control`` bits 7:1 (bit 0 is ignored), ``key`` and, if not ``None``,
    ``payload`` are counted; the result (0 or 1) makes the total number of
    one bits, parity included, odd.
    """
    ones = (control & 0xFE).bit_count() + (key & 0xFFFFFFFF).bit_count()
    if payload is not None:
        ones += (payload & 0xFFFFFFFF).bit_count()
    return 0 if ones & 1 else 1


def control_byte(pkt):
    """The full control byte of ``pkt``, payload and parity bits included."""
    c = (((pkt.type & 3) << 6) | ((pkt.bits_5_4 & 3) << 4) | ((pkt.bits_3_2 & 3) << 2)
         | (PKT_PL_BIT if pkt.payload is not None else 0))
    return c | compute_parity(c, pkt.key, pkt.payload)


def parity_ok(control, key, payload=None):
    """True if the packet, parity bit included, has odd parity."""
    return compute_parity(control, key, payload) == (control & 1)


def encode_packet(pkt):
    """:class:`Packet` -> 5 or 9 bytes (control, key LE, [payload LE]), parity set."""
    if not 0 <= pkt.key <= 0xFFFFFFFF:
        raise ProtocolError(f"packet key {pkt.key!r} does not fit in 32 bits")
    if pkt.payload is not None and not 0 <= pkt.payload <= 0xFFFFFFFF:
        raise ProtocolError(f"packet payload {pkt.payload!r} does not fit in 32 bits")
    c = control_byte(pkt)
    return PacketFormat.build(dict(
        control=dict(type=c >> 6, bits_5_4=(c >> 4) & 3, bits_3_2=(c >> 2) & 3,
                     payload=bool(c & 2), parity=bool(c & 1)),
        key=pkt.key, payload=pkt.payload))


def decode_packet(raw, check_parity=True):
    """5 or 9 bytes -> :class:`Packet`.

    Raises ProtocolError if the length does not match control bit 1, or (with
    ``check_parity``) if the parity is wrong; the router counts and drops such
    packets, so callers that emulate it can pass ``check_parity=False`` and
    use :func:`parity_ok` themselves.
    """
    raw = bytes(raw)
    if len(raw) not in (5, 9):
        raise ProtocolError(f"on-chip packet of {len(raw)} bytes; expected 5 or 9")
    try:
        c = PacketFormat.parse(raw)
    except ConstructError:
        raise ProtocolError(f"on-chip packet of {len(raw)} bytes disagrees with its payload "
                            f"bit ({'set' if raw[0] & 2 else 'clear'})") from None
    ctl = c.control
    if check_parity and not parity_ok(raw[0], c.key, c.payload):
        raise ProtocolError(f"on-chip packet control 0x{raw[0]:02x} key 0x{c.key:08x} "
                            f"has even parity")
    return Packet(ctl.type, c.key, c.payload, ctl.bits_5_4, ctl.bits_3_2)


def packet_from_tcr(tcr, key, data=None):
    """Packet from a SARK ``pkt_tx(tcr, data, key)`` call: control = TCR bits 23:16.

    E.g. SCAMP's NN transmit ``PKT_NN + PKT_PL + (link << 18)``. ``data`` is
    used only if the TCR has ``PKT_PL``.
    """
    c = (tcr >> 16) & 0xFF
    return Packet(c >> 6, key & 0xFFFFFFFF,
                  (data or 0) & 0xFFFFFFFF if c & PKT_PL_BIT else None,
                  (c >> 4) & 3, (c >> 2) & 3)


# --- P2P keys (ST scamp-p2p.c, scamp.h) ------------------------------------------

class P2pType(IntEnum):
    """SCAMP's P2P type code in key bits 17:16 (``scamp.h``)."""
    P2P_DATA = 0
    P2P_CTRL = 1
    P2P_LEVEL = 2       # "currently unimplemented"; SCAMP ignores it on receive


def p2p_key(x, y, p2p_type=P2pType.P2P_DATA):
    """P2P key: ``p2p_type << 16 | x << 8 | y`` (``p2p_send_data``: ``addr + (P2P_DATA << 16)``).

    Bits 15:0 are the chip address (destination on transmit); SCAMP's
    receive handler (``pkt_p2p_int``) takes the type from bits 17:16 and the
    peer address from bits 15:0.
    """
    return ((p2p_type & 3) << 16) | ((x & 0xFF) << 8) | (y & 0xFF)


def split_p2p_key(key):
    """-> (x, y, p2p_type) from bits 15:8, 7:0 and 17:16."""
    return (key >> 8) & 0xFF, key & 0xFF, (key >> 16) & 3
