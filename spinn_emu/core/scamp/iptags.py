"""SC&MP's IP tag table (scamp.h iptag_t; protocols §3.4.4).

Tags 0-7 are fixed (set by the host, forward or reverse); 8-15 are the
transient pool that carries SCP replies. A transient tag is freed when its
reply goes out or after ``tag_tto`` (1 << (tto - 1) x 10 ms).
"""
import socket
import time
from dataclasses import dataclass, field

from spinn_emu.consts import (IPFLAG_REVERSE, IPFLAG_STRIP, IPFLAG_TRANS, IPFLAG_VALID,
                              TAG_FIXED_SIZE, TAG_POOL_SIZE, TAG_TTO_DEFAULT)
from spinn_emu.protocol.structs import IpTag

N_TAGS = TAG_FIXED_SIZE + TAG_POOL_SIZE


@dataclass
class IpTagEntry:
    ip: bytes = b"\0\0\0\0"
    mac: bytes = b"\0" * 6
    tx_port: int = 0
    timeout: int = 0
    flags: int = 0
    count: int = 0
    rx_port: int = 0
    dest_addr: int = 0
    dest_port: int = 0
    expiry: float = 0.0
    dedupe_key: object = field(default=None, repr=False)

    @property
    def valid(self):
        return bool(self.flags & IPFLAG_VALID)

    @property
    def strip(self):
        return bool(self.flags & IPFLAG_STRIP)

    @property
    def reverse(self):
        return bool(self.flags & IPFLAG_REVERSE)

    @property
    def ip_str(self):
        return socket.inet_ntoa(self.ip)

    def build(self):
        return IpTag.build(dict(ip=self.ip, mac=self.mac, tx_port=self.tx_port,
                                timeout=self.timeout, flags=self.flags, count=self.count,
                                rx_port=self.rx_port, dest_addr=self.dest_addr,
                                dest_port=self.dest_port))


class IpTagTable:
    def __init__(self):
        self.tags = [IpTagEntry() for _ in range(N_TAGS)]
        self.tto = TAG_TTO_DEFAULT

    def tto_seconds(self):
        return (1 << max(0, self.tto - 1)) * 0.010 if self.tto else 0.010

    def new_transient(self, ip, port, dedupe_key=None):
        """iptag_new for a reply: a pool tag recording the requester, or None."""
        for t in range(TAG_FIXED_SIZE, N_TAGS):
            e = self.tags[t]
            if not e.valid:
                self.tags[t] = IpTagEntry(ip=ip, tx_port=port, timeout=self.tto,
                                          flags=IPFLAG_VALID | IPFLAG_TRANS,
                                          expiry=time.monotonic() + self.tto_seconds(),
                                          dedupe_key=dedupe_key)
                return t
        return None

    def free_pool_tag(self):
        for t in range(TAG_FIXED_SIZE, N_TAGS):
            if not self.tags[t].valid:
                return t
        return None

    def clear(self, t):
        self.tags[t] = IpTagEntry()

    def expire(self, now):
        for t in range(TAG_FIXED_SIZE, N_TAGS):
            e = self.tags[t]
            if e.valid and e.flags & IPFLAG_TRANS and e.expiry <= now:
                self.clear(t)
