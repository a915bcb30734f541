"""Wall time of each tests/spynnaker script: on a freshly started board, and in
sPyNNaker's own virtual-board mode (which maps and returns empty recordings).

    .venv/bin/python -m tests.spynnaker.measure --python .venv-spynnaker/bin/python [--repeats 3]

(``make bench-spynnaker``). Prints a markdown table for docs/spynnaker.md: the median
wall time of the whole script (sPyNNaker's boot, mapping, loading, running, extraction),
per simulated second, and whether results came back.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
#: script -> simulated ms
SCRIPTS = {"script_array_lif.py": 100, "script_poisson_lif.py": 2000, "script_izk.py": 100,
           "script_cond.py": 100, "script_delays.py": 400, "script_two_runs.py": 200,
           "script_reset.py": 200, "script_live.py": 1500}
BOARD_CFG = "[Machine]\nmachineName = {host}\nversion = 3\n"
VIRTUAL_CFG = "[Machine]\nvirtual_board = True\nversion = 3\n"


#: a script that has not ended by then is reported as hanging (the live script waits
#: for live output forever on the virtual board)
VIRTUAL_TIMEOUT = 60.0


def run_once(py, script, cfg, timeout=900.0):
    """-> (wall s, the script's RESULT or None, or "timeout")."""
    with tempfile.TemporaryDirectory() as home:
        Path(home, ".spynnaker.cfg").write_text(cfg)
        env = dict(os.environ, HOME=home)
        env.pop("PYTHONPATH", None)
        t0 = time.perf_counter()
        try:
            p = subprocess.run([py, str(HERE / script)], cwd=home, env=env,
                               capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return time.perf_counter() - t0, "timeout"
        wall = time.perf_counter() - t0
    out = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")]
    res = json.loads(out[-1][7:]) if p.returncode == 0 and out else None
    return wall, res


def has_spikes(res):
    if res is None:
        return "failed"
    if res == "timeout":
        return f"did not end in {VIRTUAL_TIMEOUT:g} s"
    for key in ("spikes", "counts", "recorded", "a"):
        if key in res:
            v = res[key]
            n = sum(len(x) for x in v) if v and isinstance(v[0], list) else sum(v)
            return f"{n} spikes"
    return "?"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--python", required=True, help="the sPyNNaker venv's python")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scripts", nargs="*", default=list(SCRIPTS), metavar="SCRIPT",
                    help="which scripts (default all)")
    args = ap.parse_args(argv)
    unknown = [s for s in args.scripts if s not in SCRIPTS]
    if unknown:
        ap.error(f"unknown script {unknown[0]} (known: {', '.join(SCRIPTS)})")
    sys.path.insert(0, str(ROOT))
    from tests.conftest import Board, new_host
    rows = []
    for script in args.scripts:
        ms = SCRIPTS[script]
        walls, res = [], None
        for _ in range(args.repeats):
            host = new_host()
            board = Board(host, booted=False)
            try:
                w, res = run_once(args.python, script, BOARD_CFG.format(host=host))
            finally:
                board.stop()
                board.cleanup()
            walls.append(w)
        vwalls, vres = [], None
        for _ in range(args.repeats):
            w, vres = run_once(args.python, script, VIRTUAL_CFG, VIRTUAL_TIMEOUT)
            vwalls.append(w)
            if vres == "timeout":
                break
        b, v = statistics.median(walls), statistics.median(vwalls)
        rows.append((script, ms / 1000, b, b / (ms / 1000), has_spikes(res),
                     "-" if vres == "timeout" else f"{v:.1f}", has_spikes(vres)))
        print(f"{script}: board {b:.1f} s, virtual {rows[-1][5]} s", file=sys.stderr,
              flush=True)
    print(f"Median of {args.repeats} runs each; wall time of the whole script.\n")
    print("| script | simulated s | board: wall s | per bio s | returned | "
          "virtual board: wall s | returned |")
    print("|---|---|---|---|---|---|---|")
    for s, sim_s, b, per, r, v, vr in rows:
        print(f"| {s} | {sim_s:g} | {b:.1f} | {per:.1f} | {r} | {v} | {vr} |")


if __name__ == "__main__":
    main()
