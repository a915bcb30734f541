"""host_tools.plotting: the figures say what they show; the emulator never needs matplotlib."""
import subprocess
import sys

import numpy as np

from host_tools import plotting


def _spikes(n, ticks, seed):
    rng = np.random.default_rng(seed)
    k = 5 * n
    return list(zip(rng.integers(0, ticks, k).tolist(), rng.integers(0, n, k).tolist()))


def test_raster_is_labelled(tmp_path):
    exc, inh = _spikes(80, 200, 1), _spikes(20, 200, 2)
    fig = plotting.raster([("exc", 80, exc), ("inh", 20, inh)], 200, title="net X, run Y")
    ax, ax_rate = fig.axes
    assert ax.get_title() == "net X, run Y"
    assert ax.get_ylabel() == "neuron index"
    assert ax_rate.get_xlabel() == "time (ms)"
    assert ax_rate.get_ylabel().startswith("rate (Hz")
    assert ax_rate.get_xlim() == (0.0, 200.0)
    assert ax.get_ylim() == (-0.5, 99.5)                     # exc 0..79, inh 80..99
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[0].startswith("exc (80 neurons,") and labels[1].startswith("inh (20 neurons,")
    # each population's points sit in its own band, in its own colour
    exc_pts, inh_pts = (c.get_offsets() for c in ax.collections[:2])
    assert exc_pts[:, 1].max() < 80 <= inh_pts[:, 1].min()
    assert ax.collections[0].get_facecolor()[0].tolist() != ax.collections[1].get_facecolor()[0].tolist()
    # the rate panel: 100 spikes per inh neuron over 0.2 s = 25 Hz on average
    inh_line = ax_rate.get_lines()[1]
    assert abs(np.mean(inh_line.get_ydata()) - len(inh) / 20 / 0.2) < 1e-9
    out = tmp_path / "r.png"
    plotting.save(fig, out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_raster_of_a_silent_population(tmp_path):
    fig = plotting.raster([("exc", 10, []), ("inh", 5, [])], 50, title="silent")
    plotting.save(fig, tmp_path / "s.png")


def test_emulator_does_not_import_matplotlib():
    code = ("import sys, spinn_emu.cli, spinn_emu.supervisor, spinn_emu.chip, spinn_emu.tick_engine, "
            "spinn_emu.bench; assert 'matplotlib' not in sys.modules, 'emulator imports matplotlib'")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
