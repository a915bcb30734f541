"""The example network files load as written; examples/lsm.toml is the LSM app's
reservoir (lsm_app.reservoir.lsm_network), field for field."""
import glob
import os

from host_tools.netfile import load_network
from lsm_app.reservoir import lsm_network
from tests.conftest import ROOT


def test_every_example_network_loads():
    files = glob.glob(os.path.join(ROOT, "examples", "*.toml"))
    assert len(files) >= 3
    for f in files:
        load_network(f)


def test_the_lsm_file_is_the_lsm_app_reservoir():
    assert load_network(os.path.join(ROOT, "examples", "lsm.toml")) == lsm_network(readouts=2)
