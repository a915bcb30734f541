"""IF_cond_exp through the spinn_host pipeline: a network file's ``lif_cond``
population, excitatory and inhibitory conductances (weights in µS, scaled by the
conductance input type's 1024 on the way into the ring buffer), mapped, loaded and
run over UDP; spikes and gsyn equal the bit-exact kernel fed the same input."""
import numpy as np
import pytest

from spinn_emu.core.kernels import lif_cond as K
from spinn_emu.protocol import regions as L
from host_tools import application as app
from host_tools import controller as ctl
from host_tools.machine import discover_machine
from host_tools.mapping import map_network
from host_tools.mapping.synapses import weights_to_int
from host_tools.network import FromList, Network, Population, Projection
from host_tools.transport import ScpConnection

TICKS = 120
APP = 44
TIMES = [[5, 6, 7, 8, 40, 41, 42, 43, 44], [20, 60]]
EXC = [(0, 0, 0.05, 1.0), (0, 1, 0.02, 1.0)]
INH = [(1, 0, 0.1, 1.0), (1, 1, 0.1, 2.0)]
I_OFFSET = [0.0, 0.0, 1.0]


def network():
    return Network(populations=[
        Population("src", "array", 2, spike_times=[[float(t) for t in ts] for ts in TIMES]),
        Population("cond", "lif_cond", 3, params={"i_offset": I_OFFSET},
                   record={"spikes": "all", "gsyn_exc": "all"}),
    ], projections=[
        Projection("src", "cond", FromList(EXC), 0.0),
        Projection("src", "cond", FromList(INH), 0.0, receptor="inhibitory"),
    ]).validate()


def reference(shifts):
    n = 3
    core = K.lif_cond_initialise(L.lif_cond_param_words([dict(i_offset=i) for i in I_OFFSET]),
                                 n)
    ring = np.zeros((TICKS + 64, 2, n), np.int64)
    for t_, conns in ((0, EXC), (1, INH)):
        for pre, post, w, d in conns:
            for t in TIMES[pre]:
                ring[t + int(d), t_, post] += int(weights_to_int(np.array([w * 1024.0]),
                                                                 shifts[t_])[0])
    rec, spiked = core.new_record(), core.new_spiked()
    spikes, gsyn = [], []
    for t in range(TICKS):
        core.tick(np.minimum(ring[t], 0xFFFF).astype(np.uint16).reshape(-1),
                  np.array(shifts, np.uint32), rec, spiked)
        spikes += [(int(i), t) for i in np.nonzero(spiked)[0]]
        gsyn.append(rec[K.REC_EXC].copy())
    return sorted(spikes), np.array(gsyn)


@pytest.mark.board
def test_lif_cond_population_spikes_and_conductances_as_the_kernel(booted_board):
    net = network()
    with ScpConnection(booted_board.host) as conn:
        m = map_network(net, discover_machine(conn), run_ticks=TICKS, pacing=L.PACING_FAST)
        n = app.load(conn, m, APP)
        app.run(conn, m, APP, n, TICKS)
        got = sorted((int(a), int(b)) for a, b in app.spikes(conn, m, "cond"))
        times, ids, ge = app.matrix(conn, m, "cond", "gsyn_exc")
        ctl.stop_application(conn, APP)
    want, want_g = reference(m.shifts["cond"])
    assert got == want
    assert {a for a, _ in want} == {0, 1, 2}         # every neuron spikes: the test means it
    order = np.argsort(ids)
    assert np.array_equal(ge[:, order], want_g[:len(times)] / 32768.0)
