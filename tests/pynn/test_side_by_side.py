"""The same PyNN script on the board (host_tools.pynn) and on NEST 3.10 (pyNN.nest):
only the simulator module differs. NEST comes from SPINN_EMU_NEST_PYTHON (``make test``
points it at .venv-spynnaker, which has nest-simulator and PyNN 0.13); without it these
tests skip with a message.

* deterministic: one neuron driven by a SpikeSourceArray gives the same number of
  spikes, each within one time step (NEST stamps a spike at the end of the step it
  happened in, the board at its start, as sPyNNaker does);
* random: 100 neurons with Poisson input and recurrent inhibition fire at mean rates
  within 10 % of each other (independent random streams; 4 s of 100 neurons).
"""
import json
import os
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPTS = os.path.join(HERE, "scripts")
NEST_PYTHON = os.environ.get("SPINN_EMU_NEST_PYTHON")

pytestmark = pytest.mark.board


def _run(python, script, sim, *args):
    out = subprocess.run([python, os.path.join(SCRIPTS, script), sim, *args],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def _nest():
    if not NEST_PYTHON or not os.path.exists(NEST_PYTHON):
        pytest.skip("pyNN.nest not available: set SPINN_EMU_NEST_PYTHON to a Python with "
                    "nest-simulator 3.10 and PyNN 0.13 (make test does)")
    ok = subprocess.run([NEST_PYTHON, "-c", "import pyNN.nest"], capture_output=True)
    if ok.returncode:
        pytest.skip(f"pyNN.nest does not import with {NEST_PYTHON}")
    return NEST_PYTHON


def test_single_neuron_spike_times_within_one_step():
    nest = _nest()
    board = _run(sys.executable, "single_neuron.py", "host_tools.pynn", "1.0")
    ref = _run(nest, "single_neuron.py", "pyNN.nest", "1.0")
    print(f"board {board['spikes']}\nNEST  {ref['spikes']}")
    assert len(board["spikes"]) == len(ref["spikes"]) >= 4
    for a, b in zip(board["spikes"], ref["spikes"]):
        assert abs(a - b) <= 1.0 + 1e-9


def test_poisson_network_mean_rate_within_10_percent():
    nest = _nest()
    board = _run(sys.executable, "poisson_network.py", "host_tools.pynn")
    ref = _run(nest, "poisson_network.py", "pyNN.nest")
    print(f"board {board['rate_hz']:.2f} Hz, NEST {ref['rate_hz']:.2f} Hz")
    assert ref["rate_hz"] > 5.0
    assert abs(board["rate_hz"] - ref["rate_hz"]) <= 0.1 * ref["rate_hz"]
