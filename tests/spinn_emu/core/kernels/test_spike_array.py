"""The SpikeSourceArray core ("array"): each source's spikes at its ticks, keyed with
colour, alone and in a worker's batch; bad parameters are refused."""
import numpy as np
import pytest

from spinn_emu.core.app_core import KernelError
from spinn_emu.core.batch import CoreBatch
from spinn_emu.core.kernels.spike_array import SpikeSourceArrayCore
from spinn_emu.core.tick_kernel import PacketSink
from spinn_emu.protocol import regions as L
from tests.spinn_emu.core.kernels.test_neuron_core import load
from tests.spinn_emu.core.test_batch import Slot

R = L.SpikeArrayRegion
KEYS = [0x5000 | (i << 4) for i in range(3)]
SPIKES = [(4, 2), (1, 0), (4, 0), (20, 1), (17, 2)]        # (tick, source), any order


def make(spikes=SPIKES, keys=KEYS):
    regions = {R.SYSTEM: L.build_system_region("array", pacing=L.PACING_FAST),
               R.SPIKE_ARRAY_PARAMS: L.build_spike_array_params(keys, spikes),
               R.PROVENANCE: L.SPIKE_ARRAY_PROVENANCE_SIZE}
    core, _ = load(regions)
    k = SpikeSourceArrayCore(core)
    k.initialise()
    return k


def expected(t):
    return [KEYS[s] | (t & 15) for tt, s in sorted(SPIKES) if tt == t]


def test_each_spike_is_sent_in_its_tick_with_colour():
    k = make()
    for t in range(25):
        sink = PacketSink()
        k.tick(t, sink)
        assert sink.arrays()[0].tolist() == expected(t), t
    assert k.spikes_sent == 5 and k.ticks_run == 25


def test_in_a_batch_it_sends_the_same():
    k = make()
    b = CoreBatch([Slot(k, 3)], [0])
    for t in range(25):
        b.tick(t)
        n = int(b.start[-1])
        assert b.out_keys[:n].tolist() == expected(t)
        assert not b.out_flags[:n].any()
    assert k.spikes_sent == 5


def test_bad_parameters_are_refused():
    with pytest.raises(L.ProtocolError, match="out of range"):
        L.build_spike_array_params(KEYS, [(3, 5)])
    raw = bytearray(L.build_spike_array_params(KEYS, SPIKES))
    raw[4 * (4 + 3) + 8:4 * (4 + 3) + 12] = (0).to_bytes(4, "little")   # 2nd tick < 1st
    raw[4 * (4 + 3):4 * (4 + 3) + 4] = (9).to_bytes(4, "little")
    with pytest.raises(L.ProtocolError, match="not sorted"):
        L.parse_spike_array_params(bytes(raw))
    with pytest.raises((KernelError, L.ProtocolError)):
        regions = {R.SYSTEM: L.build_system_region("array", pacing=L.PACING_FAST),
                   R.SPIKE_ARRAY_PARAMS: bytes(raw), R.PROVENANCE: 64}
        core, _ = load(regions)
        SpikeSourceArrayCore(core).initialise()
    assert np.array_equal(L.parse_spike_array_params(
        L.build_spike_array_params(KEYS, SPIKES)).ticks, [1, 4, 4, 17, 20])
