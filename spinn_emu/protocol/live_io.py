"""Configuration regions of the live I/O kernels (FEC 7.x layouts, words LE).

Region ids follow FEC's machine vertices: the spike injector
(``ReverseIPTagMulticastSourceMachineVertex``) and the live packet gatherer
(``LivePacketGatherMachineVertex``) both have SYSTEM = 0 and CONFIG = 1; the
injector's provenance is region 4, the gatherer's region 2.

Injector config (after FEC ``reverse_iptag_multicast_source.c`` ``struct
config``; the buffered-input fields that follow in FEC are not used)::

    0  apply_prefix   1 = OR ``prefix`` into every key
    4  prefix         e.g. the vertex's virtual key
    8  prefix_type    0 lower half-word, 1 upper half-word (sPyNNaker: 1)
    12 check_keys     1 = only send keys with (key & mask) == key_space
    16 has_key        0 = send nothing
    20 key_space
    24 mask

Gatherer config (after FEC ``live_packet_gather.c`` ``lpg_config``)::

    0  apply_prefix       key prefix in the EIEIO header (P)
    4  key_prefix
    8  prefix_type        F: 0 lower, 1 upper
    12 packet_type        EIEIO type 0-3 (sPyNNaker: 2, KEY_32_BIT)
    16 key_right_shift    keys are shifted right before packing
    20 payload_timestamp  T (sPyNNaker: 1)
    24 payload_apply_prefix  D (sPyNNaker: 1: the payload prefix = timestamp)
    28 payload_prefix     used when D and not T
    32 payload_right_shift
    36 sdp_tag            IP tag the packets go out through
    40 sdp_dest           SDP destination chip (x << 8 | y), normally 0
    44 packets_per_tick   cap on packets sent per tick (0 = no cap)
    48 received_key_mask  keys are ANDed with this before packing (0 = keep all)
"""
from dataclasses import asdict, dataclass

from construct import Int32ul, Struct

from spinn_emu.protocol.errors import ProtocolError

INJECTOR_SYSTEM_REGION = 0
INJECTOR_CONFIG_REGION = 1
INJECTOR_PROVENANCE_REGION = 4
GATHERER_SYSTEM_REGION = 0
GATHERER_CONFIG_REGION = 1
GATHERER_PROVENANCE_REGION = 2

InjectorConfigFormat = Struct(
    "apply_prefix" / Int32ul, "prefix" / Int32ul, "prefix_type" / Int32ul,
    "check_keys" / Int32ul, "has_key" / Int32ul, "key_space" / Int32ul, "mask" / Int32ul,
)

GathererConfigFormat = Struct(
    "apply_prefix" / Int32ul, "key_prefix" / Int32ul, "prefix_type" / Int32ul,
    "packet_type" / Int32ul, "key_right_shift" / Int32ul, "payload_timestamp" / Int32ul,
    "payload_apply_prefix" / Int32ul, "payload_prefix" / Int32ul,
    "payload_right_shift" / Int32ul, "sdp_tag" / Int32ul, "sdp_dest" / Int32ul,
    "packets_per_tick" / Int32ul, "received_key_mask" / Int32ul,
)


@dataclass(frozen=True)
class InjectorConfig:
    apply_prefix: int = 1
    prefix: int = 0
    prefix_type: int = 1
    check_keys: int = 0
    has_key: int = 1
    key_space: int = 0
    mask: int = 0

    def build(self):
        return InjectorConfigFormat.build(asdict(self))


@dataclass(frozen=True)
class GathererConfig:
    apply_prefix: int = 0
    key_prefix: int = 0
    prefix_type: int = 0
    packet_type: int = 2
    key_right_shift: int = 0
    payload_timestamp: int = 1
    payload_apply_prefix: int = 1
    payload_prefix: int = 0
    payload_right_shift: int = 0
    sdp_tag: int = 1
    sdp_dest: int = 0
    packets_per_tick: int = 0
    received_key_mask: int = 0

    def build(self):
        return GathererConfigFormat.build(asdict(self))


def _parse(fmt, cls, raw, what):
    n = fmt.sizeof()
    if len(raw) < n:
        raise ProtocolError(f"{what} region has {len(raw)} bytes; {n} needed")
    c = fmt.parse(raw[:n])
    return cls(**{k: v for k, v in c.items() if not k.startswith("_")})


def parse_injector_config(raw):
    cfg = _parse(InjectorConfigFormat, InjectorConfig, raw, "injector config")
    if cfg.prefix_type > 1:
        raise ProtocolError(f"injector prefix_type {cfg.prefix_type} is not 0 or 1")
    return cfg


def parse_gatherer_config(raw):
    cfg = _parse(GathererConfigFormat, GathererConfig, raw, "gatherer config")
    if cfg.packet_type > 3:
        raise ProtocolError(f"gatherer packet_type {cfg.packet_type} is not an EIEIO type")
    if cfg.prefix_type > 1:
        raise ProtocolError(f"gatherer prefix_type {cfg.prefix_type} is not 0 or 1")
    if cfg.sdp_tag > 7:
        raise ProtocolError(f"gatherer sdp_tag {cfg.sdp_tag} is not a fixed IP tag (0-7)")
    if cfg.key_right_shift > 31 or cfg.payload_right_shift > 31:
        raise ProtocolError("gatherer right shifts must be 0-31")
    return cfg
