"""spinn_host end to end: a network of LIF, Izhikevich, Poisson and spike-array
populations, mapped by host_tools.mapping over all four chips of the board, loaded
and run for 1000 ticks over UDP; its spikes equal, bit for bit, those of an integer
reference written here from the documented fixed-point rules
(chip-and-kernels §3.1-§3.9, §4; golden/README §2-§3), not from the emulator's code.

The reference takes the Poisson sources' spikes as the board recorded them (their
own generator is checked against the golden traces elsewhere) and the connections
as the mapper drew them; everything downstream -- ring buffers, exponential
synapses, LIF and Izhikevich updates, delays, colour, routing -- must agree.
Parameters are chosen so that the chip's precomputed constants are the ones the
spec tabulates (tau_m 20 and 10 ms, tau_syn 5 ms, dt 1 ms).
"""
from decimal import Decimal

import numpy as np
import pytest

from spinn_emu.consts import RTR_DIAG_COUNTERS
from spinn_emu.protocol import regions as L
from host_tools import application as app
from host_tools import controller as ctl
from host_tools.machine import discover_machine
from host_tools.mapping import map_network
from host_tools.mapping.synapses import connections
from host_tools.network import (AllToAll, FixedNumberPre, FixedProbability, Network,
                                Population, Projection)
from host_tools.transport import ScpConnection

TICKS = 1000
APP = 41
# chip-and-kernels §3.3 (dt = 1 ms): exp(-1/tau_m) as s16.15; tau_syn 5 ms decay and init, u0.32
EXP_TC = {20.0: 31170, 10.0: 29650}
DECAY5, INIT5 = 3516490311, 3892384920
MAGIC = 1311                    # §4: 0.040008544921875k
H_AFTER_SPIKE = 60620           # 1.85k, truncated


def s1615(v):
    return int(round(Decimal(str(v)) * 2 ** 15))


def wrap(x):
    return ((x + (1 << 31)) & 0xFFFFFFFF) - (1 << 31)


def mul(a, b):
    """accum x accum: floor of the 64-bit product >> 15, wrapped (numpy int64 arrays)."""
    return wrap((np.asarray(a, np.int64) * np.asarray(b, np.int64)) >> 15)


def decay(x, d):
    """decay_s1615: (bits x * u0.32 d) >> 32, floor (Python ints: no overflow)."""
    return np.array([(int(v) * d) >> 32 for v in x], np.int64)


LIF_A = dict(tau_m=20.0, cm=1.0, v_rest=-65.0, v_reset=-70.0, v_thresh=-50.0,
             tau_refrac=2.0, i_offset=0.5, tau_syn_E=5.0, tau_syn_I=5.0)
LIF_B = dict(LIF_A, tau_m=10.0, v_reset=-65.0, tau_refrac=0.1, i_offset=0.0)
IZK = dict(a=0.02, b=0.2, c=-65.0, d=8.0, i_offset=5.0, tau_syn_E=5.0, tau_syn_I=5.0)


def network():
    rng = np.random.default_rng(2)
    times = [sorted(set(rng.integers(0, TICKS, 8).tolist())) for _ in range(6)]
    return Network(seed=11, populations=[
        Population("noise", "poisson", 20, rate=40.0, record={"spikes": "all"}),
        Population("array", "array", 6, spike_times=[[float(t) for t in ts] for ts in times]),
        Population("lif_a", "lif", 120, params=dict(LIF_A), initial={"v": -60.0},
                   record={"spikes": "all"}),
        Population("lif_b", "lif", 60, params=dict(LIF_B), record={"spikes": "all"}),
        Population("izk", "izk", 100, params=dict(IZK), record={"spikes": "all"}),
    ], projections=[
        Projection("noise", "lif_a", FixedProbability(0.3), 1.2, delay=1.0),
        Projection("noise", "izk", FixedProbability(0.2), 3.0, delay=2.0),
        Projection("array", "lif_b", AllToAll(), 4.0, delay=3.0),
        Projection("lif_a", "lif_b", FixedNumberPre(15), 0.9, delay=5.0),
        Projection("lif_a", "izk", FixedProbability(0.05), 2.0, delay=4.0),
        Projection("lif_b", "lif_a", FixedProbability(0.1), 0.7, delay=2.0,
                   receptor="inhibitory"),
        Projection("izk", "lif_a", FixedProbability(0.02), 0.8, delay=7.0),
        Projection("izk", "izk", FixedProbability(0.03), 1.5, delay=16.0,
                   receptor="inhibitory"),
    ]).validate()


def reference(net, shifts, conns, source_spikes):
    """{population: sorted [(neuron, tick)]} of the neuron populations; ``conns``: the
    mapper's (pre, post, weight nA, delay ticks) per projection, ``source_spikes``:
    {source population: [(neuron, tick, count)]}."""
    pops = {p.label: p for p in net.populations}
    neu = [p for p in net.populations if p.model in ("lif", "izk")]
    st = {}
    for p in neu:
        n = p.size
        prm = {k: np.full(n, s1615(v), np.int64) for k, v in p.params.items()}
        s = dict(prm=prm, ring=np.zeros((16, 2, n), np.int64),
                 isyn=np.zeros((2, n), np.int64), spikes=[])
        if p.model == "lif":
            s["V"] = np.full(n, s1615(p.initial.get("v", -65.0)), np.int64)
            s["R"] = np.full(n, (s1615(p.params["tau_m"]) << 15) // s1615(p.params["cm"]))
            s["exp_tc"] = EXP_TC[p.params["tau_m"]]
            ref = (s1615(p.params["tau_refrac"]) << 15) // s1615(1.0)
            s["t_ref"] = -(-ref // 32768)                     # lif_ceil_accum
            s["timer"] = np.zeros(n, np.int64)
        else:
            s["V"] = np.full(n, s1615(-70.0), np.int64)
            s["U"] = np.full(n, s1615(-14.0), np.int64)
            s["h"] = np.full(n, s1615(1.0), np.int64)
        st[p.label] = s
    # synapses per (pre population): arrays (post pop, post idx, w_int, delay, type)
    out_syn = {}
    for k, pr in enumerate(net.projections):
        i, j, w, d = conns[k]
        t = 1 if pr.receptor == "inhibitory" else 0
        wi = np.rint(np.abs(w) * 2.0 ** (15 - shifts[pr.post][t])).astype(np.int64) & 0xFFFF
        out_syn.setdefault(pr.pre, []).append((pr.post, i, j, wi, d, t))
    sent = {lab: [[] for _ in range(TICKS)] for lab in pops}     # tick -> [(neuron, count)]
    for lab, sp in source_spikes.items():
        for nrn, tick, cnt in sp:
            if tick < TICKS:
                sent[lab][tick].append((nrn, cnt))
    for T in range(TICKS):
        slot = T % 16
        # 1. ring buffer slot T into isyn: isyn += (w << shift) * init >> 32
        for p in neu:
            s = st[p.label]
            for t in (0, 1):
                w = s["ring"][slot, t]
                inp = w << shifts[p.label][t]
                s["isyn"][t] += decay(inp, INIT5)
                s["ring"][slot, t] = 0
        # 2. neuron updates, in index order (vectorised: neurons are independent)
        for p in neu:
            s = st[p.label]
            prm = s["prm"]
            exc, inh = s["isyn"]
            I = wrap(exc - inh + prm["i_offset"])
            V = s["V"]
            if p.model == "lif":
                free = s["timer"] <= 0
                alpha = wrap(mul(I, s["R"]) + prm["v_rest"])
                newV = wrap(alpha - mul(s["exp_tc"], wrap(alpha - V)))
                V = np.where(free, newV, V)
                s["timer"] = np.where(free, s["timer"], s["timer"] - 1)
                fired = V >= prm["v_thresh"]
                V = np.where(fired, prm["v_reset"], V)
                s["timer"] = np.where(fired, s["t_ref"], s["timer"])
            else:
                U, h = s["U"], s["h"]
                a, b = prm["a"], prm["b"]
                pre = wrap(s1615(140.0) + I - U)
                alpha = wrap(pre + mul(wrap(s1615(5.0) + mul(MAGIC, V)), V))
                eta = wrap(V + (mul(h, alpha) >> 1))
                ah = mul(a, h)
                beta = mul(wrap(mul(b, V) - U), ah) >> 1            # GCC's order (golden §3)
                V = wrap(V + mul(h, wrap(pre - beta + mul(wrap(s1615(5.0) + mul(MAGIC, eta)),
                                                          eta))))
                U = wrap(U + mul(ah, wrap(-U - beta + mul(b, eta))))
                h = np.full(p.size, s1615(1.0), np.int64)
                fired = V >= s1615(30.0)
                V = np.where(fired, prm["c"], V)
                U = np.where(fired, wrap(U + prm["d"]), U)
                h = np.where(fired, mul(s1615(1.0), H_AFTER_SPIKE), h)
                s["U"], s["h"] = U, h
            s["V"] = V
            ids = np.flatnonzero(fired)
            s["spikes"] += [(int(q), T) for q in ids]
            sent[p.label][T] = [(int(q), 1) for q in ids]
            # exp shaping
            s["isyn"] = np.stack([decay(s["isyn"][0], DECAY5), decay(s["isyn"][1], DECAY5)])
        # 3. this tick's spikes reach their targets' ring buffers (delay d: slot T + d)
        for lab in pops:
            if not sent[lab][T]:
                continue
            for post, i, j, wi, d, t in out_syn.get(lab, []):
                ring = st[post]["ring"]
                for nrn, cnt in sent[lab][T]:
                    sel = np.flatnonzero(i == nrn)
                    for _ in range(cnt):
                        for q in sel:
                            r = ring[(T + d[q]) % 16, t]
                            r[j[q]] = min(0xFFFF, r[j[q]] + wi[q])
    return {p.label: sorted(st[p.label]["spikes"]) for p in neu}


@pytest.mark.slow
def test_a_mapped_network_spikes_as_the_integer_reference(booted_board):
    net = network()
    with ScpConnection(booted_board.host) as conn:
        machine = discover_machine(conn)
        m = map_network(net, machine, run_ticks=TICKS, pacing=L.PACING_FAST)
        chips = {m.where(s)[0] for s in m.slices}
        assert chips == set(machine.chips)                     # spread over all four
        n = app.load(conn, m, APP)
        app.run(conn, m, APP, n, TICKS)
        got = {p.label: sorted((int(a), int(b)) for a, b in app.spikes(conn, m, p.label))
               for p in net.populations if p.model in ("lif", "izk")}
        noise = app.spikes(conn, m, "noise")
        prov = app.provenance(conn, m)
        counters = [conn.read(x, y, RTR_DIAG_COUNTERS, 8) for x, y in machine.chips]
        ctl.stop_application(conn, APP)
    # the reference does not model the input spike buffer (256 packets a tick): the
    # network is sized so that it never overflows
    assert all(q.get("n_buffer_overflows", 0) == 0 for q in prov.values()), prov
    # packets crossed routers between chips (external multicast counters)
    assert sum(int.from_bytes(c[4:8], "little") > 0 for c in counters) >= 2
    # Poisson spikes as recorded: (neuron, tick, count in that tick)
    cnt = {}
    for a, b in noise.tolist():
        cnt[(a, b)] = cnt.get((a, b), 0) + 1
    array = net.population("array")
    src = {"noise": [(a, b, c) for (a, b), c in cnt.items()],
           "array": [(i, int(round(t)), 1) for i, ts in enumerate(array.spike_times)
                     for t in ts]}
    rng = np.random.default_rng([net.seed, 1])
    conns = {k: connections(net, pr, rng) for k, pr in enumerate(net.projections)}
    want = reference(net, m.shifts, conns, src)
    for lab in want:
        assert len(got[lab]) > 50, (lab, len(got[lab]))       # the network is not silent
        assert got[lab] == want[lab], (lab, len(got[lab]), len(want[lab]),
                                       next((a, b) for a, b in zip(got[lab], want[lab])
                                            if a != b) if got[lab] != want[lab] else None)
