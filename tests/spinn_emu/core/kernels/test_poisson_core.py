"""The poisson tick kernel: regions from the host builders, counts equal to poisson_tick's
for the same seed (and to the golden traces), one payload packet per spiking source,
[time, n_buffers, bitfields] records, live rate changes, refusals."""
import json

import numpy as np
import pytest

from spinn_emu.consts import SDRAM_BASE_USER, SDRAM_SYS, VCPU_BASE, VCPU_SIZE
from spinn_emu.core.aplx import kernel_class
from spinn_emu.core.app_core import KernelError
from spinn_emu.core.kernels import poisson as P
from spinn_emu.core.kernels.fixed import s1615
from spinn_emu.core.kernels.poisson_core import PoissonSourceCore
from spinn_emu.core.tick_kernel import PacketSink
from spinn_emu.memory import Memory, SarkHeap
from spinn_emu.golden import DEFAULT_DIR as GOLDEN     # the project's own set, tests/golden
from spinn_emu.protocol import regions as L
from host_tools.mapping import rules

R = L.PoissonRegion
BASE = 0x61000000
KEY = 0x00040000


class FakeChip:
    def __init__(self):
        self.mem = Memory()
        self.sdram_heap = SarkHeap(self.mem, SDRAM_BASE_USER, SDRAM_SYS)
        # the block BASE's regions lie in, allocated as a host would (app 0)
        assert self.sdram_heap.alloc(BASE + 0x1000000 - SDRAM_BASE_USER, 0)


class FakeCore:
    def __init__(self, p=2):
        self.chip = FakeChip()
        self.vcpu = VCPU_BASE + VCPU_SIZE * p
        self.app_id = 31
        self.overruns = 0
        self.iobuf = []

    def log(self, text):
        self.iobuf.append(text)


def regions(sources, *, seed=7, keys=True, ncb=4, expander=True, mask=0, space=1 << 18,
            max_spikes=1, changes=None):
    n = len(sources)
    out = {
        R.SYSTEM: L.build_system_region("poisson", pacing=L.PACING_FAST),
        R.POISSON_PARAMS: L.build_poisson_params(
            n, L.mars_kiss_seed(seed), keys=rules.neuron_keys(KEY, n, ncb) if keys else None,
            set_rate_neuron_id_mask=mask, max_spikes_per_tick=max_spikes, n_colour_bits=ncb),
        R.RATES: 4 * (2 + 6 * max(len(s) for s in sources)) * n,   # filled by the expander
        R.SPIKE_HISTORY: L.build_recording_header([space]),
        R.PROVENANCE: L.POISSON_PROVENANCE_SIZE,
        R.SDRAM_EDGE_PARAMS: L.build_poisson_sdram_edge(),
    }
    if expander:
        out[R.EXPANDER] = L.build_poisson_expander(sources)
    else:
        out[R.RATES] = L.build_poisson_rates(sources)
    out.update(changes or {})
    return {k: v for k, v in out.items() if v is not None}


def make(regs):
    core = FakeCore()
    lay = L.layout_regions(BASE, regs)
    for addr, data in lay.writes:
        core.chip.mem.write(addr, data)
    core.chip.mem.write_word(core.vcpu + 112, BASE)
    k = kernel_class("poisson")(core)
    k.initialise()
    return k, core, lay


def reference(sources, seed=7):
    g = L.parse_poisson_params(L.build_poisson_params(len(sources), L.mars_kiss_seed(seed),
                                                      keys=[0] * len(sources)))
    return P.poisson_initialise(g.words(), L.parse_poisson_rates(L.build_poisson_rates(sources),
                                                                 len(sources)))


def step(k, t, extra=None):
    sink = PacketSink()
    k.tick(t, sink)
    if extra is not None:
        k.receive(t, *extra)
    k.end_tick(t)
    return sink.arrays()


def records(core, lay, n):
    mem = core.chip.mem
    ch = L.parse_recording_header(mem.read(lay.addresses[R.SPIKE_HISTORY], 16))[0]
    return ch, L.parse_poisson_spike_records(mem.read(ch.data, ch.size) if ch.size else b"", n)


SOURCES = [[(5.0, 0.0, None)], [(100.0, 0.0, None)], [(20000.0, 0.0, None)],
           [(300.0, 50.0, 100.0), (1000.0, 200.0, None)], [(0.0, 0.0, None)]]


@pytest.mark.parametrize("expander", [True, False], ids=["expander", "rates"])
def test_counts_packets_and_records_equal_poisson_tick(expander):
    n = len(SOURCES)
    k, core, lay = make(regions(SOURCES, expander=expander))
    assert kernel_class("poisson") is PoissonSourceCore
    assert core.iobuf[0].startswith("poisson: 5 sources (2 slow, 2 fast, 1 faster)")
    ref = reference(SOURCES)
    c = ref.new_counts()
    exp_records = []
    for t in range(400):
        keys, pls, flags = step(k, t)
        ref.tick(t, c)
        idx = np.nonzero(c)[0]
        assert keys.tolist() == [(KEY + (i << 4)) | (t & 15) for i in idx], t
        assert pls.tolist() == c[idx].tolist() and flags.tolist() == [1] * idx.size
        if idx.size:
            exp_records.append((t, c.astype(np.int64).copy()))
    assert np.array_equal(k.model.seed, ref.seed)
    ch, recs = records(core, lay, n)
    assert len(recs) == len(exp_records) and not ch.missing
    for (t, got), (te, want) in zip(recs, exp_records):
        assert t == te and np.array_equal(got, want)
    k.pause(399)
    prov = L.parse_provenance(core.chip.mem.read(lay.addresses[R.PROVENANCE],
                                                 L.POISSON_PROVENANCE_SIZE),
                              L.POISSON_PROVENANCE_FIELDS)
    assert prov["ticks_run"] == 400
    assert prov["spikes_generated"] == sum(int(c.sum()) for _, c in exp_records)
    assert prov["packets_sent"] == sum(int((c > 0).sum()) for _, c in exp_records)


def test_golden_traces_through_the_regions():
    files = sorted((GOLDEN / "poisson").glob("*.json"))
    assert files, f"no golden Poisson traces under {GOLDEN}"
    for f in files:
        case = json.loads(f.read_text())
        inp = case["inputs"]
        n = len(inp["rates_hz"])
        raw = L.build_poisson_params(
            n, L.mars_kiss_seed(inp["numpy_seed"]), keys=[(i + 1) << 8 for i in range(n)],
            max_spikes_per_tick=rules.poisson_max_spikes_per_tick(max(inp["rates_hz"])))
        assert list(np.frombuffer(raw[:56], "<u4")) == inp["host_global_words"], f.name
        regs = regions([[(r, 0.0, None)] for r in inp["rates_hz"]], seed=inp["numpy_seed"],
                       changes={R.POISSON_PARAMS: raw})
        k, core, lay = make(regs)
        counts = np.zeros((n, case["n_ticks"]), np.int64)
        for t in range(case["n_ticks"]):
            keys, pls, _ = step(k, t)
            for key, c in zip(keys.tolist(), pls.tolist()):
                counts[(key >> 8) - 1, t] = c
        assert counts.tolist() == case["outputs"]["counts"], f.name
        assert [int(x) for x in k.model.seed] == case["outputs"]["constants"]["seed_end"]


def test_live_rate_change_applies_at_the_next_tick_in_arrival_order():
    src = [[(10.0, 0.0, None)], [(10.0, 0.0, None)]]
    k, core, lay = make(regions(src, mask=0x000000FF))
    ref = reference(src)
    c = ref.new_counts()
    changes = [(1, s1615(200.0)), (0, s1615(3000.0)), (1, s1615(50.0)), (7, s1615(9.0))]
    pkt = (np.array([0x00050000 | i for i, _ in changes], np.uint32),
           np.array([p & 0xFFFFFFFF for _, p in changes], np.uint32), np.ones(4, np.uint8))
    for t in range(60):
        if t == 21:                        # received during tick 20, applied before tick 21
            for i, p in changes[:3]:       # source 7 does not exist: ignored
                P.poisson_live_rate(i, p & 0xFFFFFFFF, ref.src, ref.glob, ref.seed)
        keys, pls, _ = step(k, t, pkt if t == 20 else None)
        ref.tick(t, c)
        assert pls.tolist() == c[np.nonzero(c)[0]].tolist(), t
    assert np.array_equal(k.model.seed, ref.seed)
    assert k.provenance()["rate_changes_applied"] == 3
    # MC packets without payload are not rate changes
    step(k, 60, (pkt[0], pkt[1], np.zeros(4, np.uint8)))
    assert k.provenance()["rate_changes_applied"] == 3


def test_rate_change_buffer_overflow_drops_and_counts():
    # 1 source: circular_buffer(2 * 1 + 1) -> 4 entries, 3 usable -> one change per tick
    k, _, _ = make(regions([[(10.0, 0.0, None)]], mask=0xFF))
    pkt = (np.zeros(3, np.uint32), np.full(3, s1615(100.0), np.uint32), np.ones(3, np.uint8))
    step(k, 0, pkt)
    step(k, 1)
    p = k.provenance()
    assert p["rate_changes_applied"] == 1 and p["rate_changes_dropped"] == 2


def test_no_key_records_but_sends_nothing():
    k, core, lay = make(regions([[(2000.0, 0.0, None)]], keys=False))
    sent = [len(step(k, t)[0]) for t in range(20)]
    assert sent == [0] * 20
    _, recs = records(core, lay, 1)
    assert len(recs) > 10


def test_recording_buffer_grows_beyond_max_spikes_per_tick():
    # max_spikes_per_tick 1 declared, but 20 kHz gives ~20 per tick: the record still holds all
    k, core, lay = make(regions([[(20000.0, 0.0, None)]], max_spikes=1))
    total = sum(int(step(k, t)[1].sum()) for t in range(10))
    _, recs = records(core, lay, 1)
    assert sum(int(c[0]) for _, c in recs) == total > 100


BAD = [
    ("seed y 0", {R.POISSON_PARAMS: L.build_poisson_params(1, [1, 0, 2, 3])}, "seed y is 0"),
    ("wrong kernel", {R.SYSTEM: L.build_system_region("lif")}, "not 'poisson'"),
    ("no rates", {R.EXPANDER: None, R.RATES: 64}, r"region 2 \(rates\) is empty"),
    ("expander for 2 sources", {R.EXPANDER: L.build_poisson_expander([[(1.0, 0.0, None)]] * 2)},
     "describe 2 sources, the parameters say 1"),
    ("sdram edge", {R.SDRAM_EDGE_PARAMS: np.array([0x60000000, 8, 0], "<u4").tobytes()},
     "direct Poisson input is not emulated"),
    ("no recording header", {R.SPIKE_HISTORY: None}, r"region 3 \(spike history\) has no pointer"),
    ("no provenance region", {R.PROVENANCE: None}, "no pointer"),
]


@pytest.mark.parametrize("what, change, why", BAD, ids=[b[0] for b in BAD])
def test_bad_regions_are_refused_with_a_reason(what, change, why):
    regs = regions([[(1.0, 0.0, None)]], changes=change)
    core = FakeCore()
    lay = L.layout_regions(BASE, regs)
    for addr, data in lay.writes:
        core.chip.mem.write(addr, data)
    core.chip.mem.write_word(core.vcpu + 112, BASE)
    with pytest.raises(KernelError, match=why):
        PoissonSourceCore(core).initialise()
