"""A pcap writer for ``--pcap FILE``: every UDP datagram into and out of the
board, as raw IPv4 (LINKTYPE_RAW = 101) packets that tshark/wireshark read.
"""
import struct
import time

from construct import Int16ub, Int32ul, Int16ul, Int8ub, Bytes, Struct

PcapGlobalHeader = Struct(
    "magic" / Int32ul, "version_major" / Int16ul, "version_minor" / Int16ul,
    "thiszone" / Int32ul, "sigfigs" / Int32ul, "snaplen" / Int32ul, "network" / Int32ul,
)
PcapRecordHeader = Struct("ts_sec" / Int32ul, "ts_usec" / Int32ul, "incl_len" / Int32ul,
                          "orig_len" / Int32ul)
Ipv4Header = Struct(
    "ver_ihl" / Int8ub, "tos" / Int8ub, "total_length" / Int16ub, "ident" / Int16ub,
    "flags_frag" / Int16ub, "ttl" / Int8ub, "proto" / Int8ub, "checksum" / Int16ub,
    "src" / Bytes(4), "dst" / Bytes(4),
)
UdpHeader = Struct("src_port" / Int16ub, "dst_port" / Int16ub, "length" / Int16ub,
                   "checksum" / Int16ub)
LINKTYPE_RAW = 101


def _ip(addr):
    return bytes(int(o) for o in addr.split("."))


def _csum(data):
    if len(data) % 2:
        data += b"\0"
    s = sum(struct.unpack(f"!{len(data) // 2}H", data))
    while s >> 16:
        s = (s & 0xFFFF) + (s >> 16)
    return ~s & 0xFFFF


def udp_packet(src, sport, dst, dport, payload, ident=0):
    udp = UdpHeader.build(dict(src_port=sport, dst_port=dport, length=8 + len(payload), checksum=0))
    hdr = dict(ver_ihl=0x45, tos=0, total_length=20 + len(udp) + len(payload), ident=ident & 0xFFFF,
               flags_frag=0x4000, ttl=64, proto=17, checksum=0, src=_ip(src), dst=_ip(dst))
    hdr["checksum"] = _csum(Ipv4Header.build(hdr))
    return Ipv4Header.build(hdr) + udp + payload


class PcapWriter:
    def __init__(self, path):
        self.f = open(path, "wb")
        self.f.write(PcapGlobalHeader.build(dict(magic=0xA1B2C3D4, version_major=2,
                                                 version_minor=4, thiszone=0, sigfigs=0,
                                                 snaplen=65535, network=LINKTYPE_RAW)))
        self.n = 0

    def write(self, src, sport, dst, dport, payload):
        pkt = udp_packet(src, sport, dst, dport, payload, self.n)
        t = time.time()
        self.f.write(PcapRecordHeader.build(dict(ts_sec=int(t), ts_usec=int((t % 1) * 1e6),
                                                 incl_len=len(pkt), orig_len=len(pkt))) + pkt)
        self.f.flush()
        self.n += 1

    def close(self):
        self.f.close()


def read_pcap(path):
    """-> [(src, sport, dst, dport, payload)] for the UDP records of a capture."""
    out = []
    with open(path, "rb") as f:
        raw = f.read()
    g = PcapGlobalHeader.parse(raw[:24])
    if g.magic != 0xA1B2C3D4 or g.network != LINKTYPE_RAW:
        raise ValueError(f"{path}: not a raw-IP pcap written by spinn_emu")
    pos = 24
    while pos + 16 <= len(raw):
        rec = PcapRecordHeader.parse(raw[pos:pos + 16])
        pkt = raw[pos + 16:pos + 16 + rec.incl_len]
        pos += 16 + rec.incl_len
        ip = Ipv4Header.parse(pkt[:20])
        if ip.proto != 17:
            continue
        udp = UdpHeader.parse(pkt[20:28])
        out.append((".".join(map(str, ip.src)), udp.src_port, ".".join(map(str, ip.dst)),
                    udp.dst_port, pkt[28:28 + udp.length - 8]))
    return out
