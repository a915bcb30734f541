"""host_tools.pynn beyond PyNN's scenarios: weights as loaded, Poisson rates between
runs, live I/O, errors, and the thesis reservoir script on the board and on NEST."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
LSM = os.path.join(ROOT, "examples", "lsm_pynn.py")
pytestmark = pytest.mark.board


@pytest.fixture
def sim():
    import host_tools.pynn as sim
    yield sim
    sim.end()


def test_weights_are_reported_as_given_then_as_loaded(sim):
    """Before the run: the script's values; after: the chip's fixed point (sPyNNaker's
    get), here 0.123456 nA at the ring-buffer shift of the post population."""
    from host_tools.mapping.synapses import weights_to_int
    sim.setup(timestep=1.0)
    a = sim.Population(3, sim.SpikeSourceArray(spike_times=[[1.0], [2.0], [3.0]]))
    b = sim.Population(2, sim.IF_curr_exp())
    prj = sim.Projection(a, b, sim.AllToAllConnector(),
                         sim.StaticSynapse(weight=0.123456, delay=1.4))
    w0 = prj.get("weight", format="array")
    assert np.all(w0 == 0.123456)
    sim.run(5.0)
    w1, d1 = prj.get(["weight", "delay"], format="array")
    shift = sim.simulator.state.session.mapping.shifts["p1"][0]
    want = int(weights_to_int(np.array([0.123456]), shift)[0]) * 2.0 ** (shift - 15)
    assert np.all(w1 == want) and want != 0.123456
    assert np.all(d1 == 1.0)                       # whole time steps


def test_poisson_rate_changes_between_runs(sim):
    sim.setup(timestep=1.0)
    src = sim.Population(20, sim.SpikeSourcePoisson(rate=0.0))
    src.record("spikes")
    sim.run(200.0)
    src.set(rate=200.0)
    sim.run(200.0)
    st = src.get_data().segments[0].spiketrains
    times = np.concatenate([s.magnitude for s in st])
    assert (times < 200.0).sum() == 0
    assert 20 * 0.2 * 200 * 0.7 < (times >= 200.0).sum() < 20 * 0.2 * 200 * 1.3


def test_live_injection_and_output(sim):
    """A SpikeInjector drives a population whose spikes come back live, in real time:
    sPyNNaker's external_devices pattern (start callback sends, receive callback gets)."""
    ext = sim.external_devices
    sim.setup(timestep=1.0)
    inj = sim.Population(4, ext.SpikeInjector(), label="in")
    out = sim.Population(4, sim.IF_curr_exp(tau_syn_E=2.0), label="out")
    sim.Projection(inj, out, sim.OneToOneConnector(), sim.StaticSynapse(weight=20.0, delay=1.0))
    ext.activate_live_output_for(out)
    out.record("spikes")
    got = []
    conn = ext.LiveSpikesConnection(receive_labels=["out"], send_labels=["in"])
    conn.add_receive_callback("out", lambda label, t, ids: got.extend((t, i) for i in ids))

    def start(label, c):
        import time
        for _ in range(5):
            time.sleep(0.1)
            c.send_spikes("in", [0, 2])
    conn.add_start_resume_callback("in", start)
    sim.run(1000.0)
    import time
    time.sleep(0.2)
    rec = out.get_data().segments[0].spiketrains
    assert len(rec[0]) >= 3 and len(rec[2]) >= 3 and len(rec[1]) == len(rec[3]) == 0
    assert sorted({i for _, i in got}) == [0, 2]
    assert len(got) == sum(len(s) for s in rec)


def test_errors_name_what_the_board_supports(sim):
    from pyNN import errors
    sim.setup(timestep=1.0)
    with pytest.raises(NotImplementedError, match="IF_curr_alpha is not supported.*IF_curr_exp"):
        sim.Population(2, sim.IF_curr_alpha())
    with pytest.raises(NotImplementedError, match="StaticSynapse"):
        sim.TsodyksMarkramSynapse(U=0.5)
    a = sim.Population(2, sim.IF_curr_exp())
    with pytest.raises(errors.ConnectionError, match="1 to 16 time steps"):
        sim.Projection(a, a, sim.AllToAllConnector(), sim.StaticSynapse(weight=0.1, delay=20.0))
    with pytest.raises(errors.ConnectionError, match="must be positive"):   # PyNN's check
        sim.Projection(a, a, sim.AllToAllConnector(), sim.StaticSynapse(weight=-0.1),
                       receptor_type="excitatory")
    with pytest.raises(NotImplementedError, match="timestep 0.01"):
        sim.setup(timestep=0.01)


def _lsm(python, path, *args):
    r = subprocess.run([python, path, "--ms", "500", *args], capture_output=True, text=True,
                       timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_thesis_reservoir_script_on_board_and_nest(tmp_path):
    """examples/lsm_pynn.py on the board, then on NEST with only its import line
    changed (skipped without SPINN_EMU_NEST_PYTHON)."""
    board = _lsm(sys.executable, LSM)
    print(board)
    assert board["simulator"] == "host_tools.pynn" and board["exc_rate_hz"] > 1.0
    nest_py = os.environ.get("SPINN_EMU_NEST_PYTHON")
    if not nest_py or not os.path.exists(nest_py):
        pytest.skip("pyNN.nest not available: set SPINN_EMU_NEST_PYTHON (make test does)")
    src = open(LSM).read()
    assert src.count("import host_tools.pynn as sim\n") == 1
    nest_script = tmp_path / "lsm_nest.py"
    nest_script.write_text(src.replace("import host_tools.pynn as sim\n",
                                       "import pyNN.nest as sim\n"))
    ref = _lsm(nest_py, str(nest_script))
    print(ref)
    assert ref["simulator"] == "pyNN.nest" and ref["exc_rate_hz"] > 1.0
    # the same network: rates of the same order (not a statistical test)
    assert 0.5 < board["exc_rate_hz"] / ref["exc_rate_hz"] < 2.0


def test_same_script_same_spikes_and_fractional_runs(sim):
    """No live input: the same network and seed give bit-identical spikes (here twice in
    one process, reloaded by setup()); run() in fractions of a step never drifts."""
    def once():
        sim.setup(timestep=0.1, seed=7)
        src = sim.Population(30, sim.SpikeSourcePoisson(rate=80.0))
        cells = sim.Population(20, sim.IF_cond_exp())
        sim.Projection(src, cells, sim.FixedProbabilityConnector(
            0.3, rng=sim.NumpyRNG(seed=3)), sim.StaticSynapse(weight=0.02, delay=0.5))
        cells.record("spikes")
        for _ in range(8):
            sim.run(12.55)                   # 125.5 steps each: 1004 in all
        t = sim.get_current_time()
        st = cells.get_data().segments[0].spiketrains
        return t, [s.magnitude.tolist() for s in st]
    t1, a = once()
    t2, b = once()
    assert t1 == pytest.approx(100.4) and sim.simulator.state.ticks_now() == 1004
    assert a == b and sum(map(len, a)) > 20


def test_izhikevich_and_conductance_recordings(sim):
    """PyNN's Izhikevich on the izk kernel; IF_cond_exp's gsyn in µS with its units."""
    sim.setup(timestep=1.0)
    izk = sim.Population(3, sim.Izhikevich(i_offset=[0.0, 10.0, 20.0]))
    izk.initialize(v=-70.0, u=-14.0)
    izk.record(["spikes", "v"])
    src = sim.Population(2, sim.SpikeSourceArray(spike_times=[[5.0, 6.0], [20.0]]))
    cond = sim.Population(2, sim.IF_cond_exp())
    sim.Projection(src, cond, sim.OneToOneConnector(), sim.StaticSynapse(weight=0.05))
    cond.record(["gsyn_exc", "v"])
    sim.run(100.0)
    seg = izk.get_data().segments[0]
    n = [len(s) for s in seg.spiketrains]
    assert n[0] == 0 and 0 < n[1] < n[2]
    assert seg.analogsignals[0].shape == (100, 3)
    g = [a for a in cond.get_data().segments[0].analogsignals if a.name == "gsyn_exc"][0]
    assert str(g.units.dimensionality) == "uS"
    gm = g.magnitude
    assert gm[:6].max() == 0.0 and 0.04 < gm[:, 0].max() < 0.11 and gm[:20, 1].max() == 0.0
