"""Network files: what they express and the one-line errors for what they get wrong."""
import pytest

from host_tools.netfile import NetworkFileError, load_network
from host_tools.network import Distribution, FixedProbability, FromList

GOOD = """
[network]
seed = 3

[[population]]
label = "in"
model = "poisson"
size = 4
rate = [5.0, 10.0, 15.0, 20.0]

[[population]]
label = "exc"
model = "lif"
size = 10
params = { tau_m = 10.0, i_offset = { distribution = "uniform", low = 0.0, high = 0.5 } }
initial = { v = -60.0 }
record = { spikes = "all", v = [0, 1] }
live_output = true

[[projection]]
pre = "in"
post = "exc"
connector = { type = "fixed_probability", p = 0.5 }
weight = { distribution = "normal", mu = 0.5, sigma = 0.1 }
delay = 2.0

[[projection]]
pre = "exc"
post = "exc"
connector = { type = "from_list", connections = [[0, 1], [1, 2]] }
weight = 0.2
receptor = "inhibitory"
"""


def write(tmp_path, text):
    p = tmp_path / "net.toml"
    p.write_text(text)
    return p


def test_a_good_file_gives_the_network(tmp_path):
    net = load_network(write(tmp_path, GOOD))
    assert net.seed == 3
    inp, exc = net.populations
    assert inp.model == "poisson" and inp.rate == [5.0, 10.0, 15.0, 20.0]
    assert exc.params["tau_m"] == 10.0
    assert exc.params["i_offset"] == Distribution("uniform", {"low": 0.0, "high": 0.5})
    assert exc.recorded("v").tolist() == [0, 1] and exc.recorded("spikes").size == 10
    p0, p1 = net.projections
    assert p0.connector == FixedProbability(0.5) and p0.delay == 2.0
    assert isinstance(p1.connector, FromList) and p1.receptor == "inhibitory"


@pytest.mark.parametrize("change, field, reason", [
    (('size = 10', 'size = 0'), "population[1]", "size must be a positive integer"),
    (('model = "lif"', 'model = "hh"'), "population[1]", "model 'hh' is not one of"),
    (('tau_m = 10.0', 'tau_q = 10.0'), "population[1]", "unknown parameter 'tau_q'"),
    (('pre = "in"', 'pre = "nowhere"'), "projection[0]", "pre 'nowhere' is not a population"),
    (('p = 0.5', 'p = 1.5'), "projection[0].connector", "p = 1.5 is not in [0, 1]"),
    (('type = "fixed_probability"', 'type = "ring"'), "projection[0].connector.type",
     "'ring' is not one of"),
    (('mu = 0.5, sigma = 0.1', 'mu = 0.5'), "projection[0].weight", "missing sigma"),
    (('delay = 2.0', 'delay = "soon"'), "projection[0].delay", "expected a number"),
    (('v = [0, 1]', 'v = [0, 99]'), "population[1]", "neuron id outside 0..9"),
    (('live_output = true', 'live_ouput = true'), "population[1].live_ouput", "unknown field"),
    (('receptor = "inhibitory"', 'receptor = "both"'), "projection[1]", "receptor 'both'"),
])
def test_each_mistake_gets_one_line_naming_file_field_and_reason(tmp_path, change, field,
                                                                  reason):
    path = write(tmp_path, GOOD.replace(*change, 1))
    with pytest.raises(NetworkFileError) as e:
        load_network(path)
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: {field}"), msg
    assert reason in msg, msg


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(NetworkFileError, match="cannot read"):
        load_network(tmp_path / "missing.toml")
    with pytest.raises(NetworkFileError, match="not valid TOML"):
        load_network(write(tmp_path, "[[population]\nlabel ="))
    with pytest.raises(NetworkFileError, match="at least one"):
        load_network(write(tmp_path, "[network]\nseed = 1\n"))
