"""The live packet gatherer's compiled packing of sPyNNaker's default packets (0x38nn:
count, 0x38, u32 timestamp, u32 keys) gives the bytes of the protocol's own encoder,
for any number of keys (split at 62 per packet), with the key mask and shift."""
from types import SimpleNamespace

import numpy as np
import pytest

from spinn_emu.core.kernels.gatherer import LivePacketGatherer
from spinn_emu.protocol.eieio import EieioType, encode_key32_timestamp_packets


def gatherer(mask=0, shift=0, per_tick=0):
    sent = []
    chip = SimpleNamespace(route_sdp=sent.append, x=0, y=0)
    g = LivePacketGatherer.__new__(LivePacketGatherer)
    g.core = SimpleNamespace(chip=chip, p=3)
    g.cfg = SimpleNamespace(received_key_mask=mask, key_right_shift=shift,
                            payload_right_shift=0, packets_per_tick=per_tick, sdp_dest=0,
                            sdp_tag=1, packet_type=EieioType.KEY_32_BIT, payload_timestamp=1,
                            payload_apply_prefix=1, apply_prefix=0)
    g.keys, g.pls = [], []
    g.n_events = g.n_packets = g.dropped = 0
    g.default = True
    return g, sent


@pytest.mark.parametrize("n", [1, 61, 62, 63, 125, 300])
def test_default_packets_are_the_encoders_bytes(n):
    g, sent = gatherer()
    keys = (np.arange(n, dtype=np.uint32) * 2654435761) & 0xFFFFFFFF
    half = n // 2
    z = np.zeros(n, np.uint32)
    g.receive(7, keys[:half].astype(np.uint32), z[:half], z[:half].astype(np.uint8))
    g.receive(7, keys[half:].astype(np.uint32), z[half:], z[half:].astype(np.uint8))
    g.end_tick(0x12345678)
    assert [m.data for m in sent] == encode_key32_timestamp_packets(keys, 0x12345678)
    assert g.n_events == n and g.n_packets == len(sent)
    assert all(m.tag == 1 and m.srce_port_cpu == (3 << 5) | 3 for m in sent)


def test_mask_shift_and_packets_per_tick():
    g, sent = gatherer(mask=0xFFFF0000, shift=16, per_tick=1)
    keys = np.arange(100, dtype=np.uint32) * 0x10001
    g.receive(0, keys, np.zeros(100, np.uint32), np.zeros(100, np.uint8))
    g.end_tick(5)
    want = encode_key32_timestamp_packets((keys & 0xFFFF0000) >> 16, 5)
    assert [m.data for m in sent] == want[:1] and g.dropped == len(want) - 1
