"""The thesis' Fig. 6.13 stability verdicts, measured on the board: the N = 200
reservoir driven for 40 ms is stable (silent within 60 ms after) only with the weakest
excitation and with inhibition raised to 4 x excitation."""
import numpy as np

from spinn_emu.protocol import regions as L
from host_tools import application as app
from host_tools import controller as ctl
from host_tools.machine import discover_machine
from host_tools.mapping import map_network
from host_tools.transport import ScpConnection
from lsm_app import stability as S


def test_fig_6_13_verdicts_match_the_thesis(booted_board):
    got = []
    with ScpConnection(booted_board.host) as conn:
        machine = discover_machine(conn)
        for k, (label, mu_e, mu_i) in enumerate(S.FIG_6_13):
            m = map_network(S.stability_network(200, mu_e, mu_i), machine, run_ticks=300,
                            pacing=L.PACING_FAST)
            n = app.load(conn, m, 100 + k)
            app.run(conn, m, 100 + k, n, 300)
            sp = np.concatenate([app.spikes(conn, m, "exc"), app.spikes(conn, m, "inh")])
            ctl.stop_application(conn, 100 + k)
            assert len(sp) > 50, label                     # the stimulus drove it
            got.append(S.verdict(sp[:, 1])[0])
    assert got == S.THESIS_STABLE, list(zip([s[0] for s in S.FIG_6_13], got))


def test_the_lsm_stability_command_prints_the_table_and_plots(booted_board, tmp_path):
    import os
    import subprocess
    import sys
    png = tmp_path / "stability.png"
    lsm = os.path.join(os.path.dirname(sys.executable), "lsm")
    r = subprocess.run([lsm, "--board", booted_board.host, "stability", "--ms", "200",
                        "--plot", str(png)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    rows = [ln for ln in r.stdout.splitlines() if ln.startswith("| ") and "N |" not in ln]
    assert len(rows) == 7
    assert [("| stable |" in ln) for ln in rows[:5]] == S.THESIS_STABLE
    assert png.stat().st_size > 20_000
