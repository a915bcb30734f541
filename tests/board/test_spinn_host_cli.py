"""The spinn_host console script: each command against a booted board, and each
failure answered with one line and a non-zero exit (no board there, bad files,
a network too big for the machine, bad arguments)."""
import os
import socket
import struct
import subprocess
import sys
import time

import numpy as np
import pytest

from tests.conftest import ROOT

EXAMPLES = os.path.join(ROOT, "examples")
SCRIPT = os.path.join(os.path.dirname(sys.executable), "spinn_host")


def spinn_host(*args, stdin=None, timeout=120, cwd=None):
    return subprocess.run([SCRIPT, *args], capture_output=True, text=True, input=stdin,
                          timeout=timeout, cwd=cwd)


def one_line_failure(r, *words):
    assert r.returncode != 0, r.stdout + r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("spinn_host: error")
             or ln.startswith("usage") is False and "error" in ln]
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    for w in words:
        assert w in lines[0], lines[0]


def test_run_reports_and_writes_recordings_and_a_raster(booted_board, tmp_path):
    out, png = tmp_path / "run.npz", tmp_path / "raster.png"
    r = spinn_host("--board", booted_board.host, "run", os.path.join(EXAMPLES, "small.toml"),
                   "--ms", "300", "--out", str(out), "--plot", str(png))
    assert r.returncode == 0, r.stderr
    assert "mapped 373 neurons" in r.stderr and "loaded 5 cores" in r.stderr
    assert "exc:" in r.stdout and "Hz mean" in r.stdout
    d = np.load(out)
    assert d["spikes_exc"].shape[1] == 2 and len(d["spikes_exc"]) > 100
    assert d["v_exc"].shape == (300, 3) and d["v_exc_ids"].tolist() == [0, 1, 2]
    assert png.stat().st_size > 10_000


def test_load_inject_listen_ps_routes_counters_iobuf_stop(booted_board, tmp_path):
    host = booted_board.host
    live = str(tmp_path / "live.json")
    plain = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)      # a client of its own
    plain.bind(("127.0.0.1", 0))
    plain.settimeout(5.0)
    to = f"127.0.0.1:{plain.getsockname()[1]}"
    r = spinn_host("--board", host, "load", os.path.join(EXAMPLES, "live.toml"), "--live", live,
                   "--output-to", to)
    assert r.returncode == 0, r.stderr
    assert f"raw EIEIO to {host}:12345" in r.stdout and "live output: out" in r.stdout
    assert f"live output to {to}" in r.stdout
    # the plain socket client of docs/live_io.md: ids in on port 12345, keys out
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.sendto(struct.pack("<BBH", 1, 0, 4), (host, 12345))
    raw = plain.recv(1024)
    n, tick = raw[0], struct.unpack_from("<I", raw, 2)[0]
    assert raw[1] == 0x38 and tick > 0
    assert (struct.unpack_from(f"<{n}I", raw, 6)[0] & 0xFFF) >> 4 == 4
    plain.close()
    s.close()
    listener = subprocess.Popen([SCRIPT, "--board", host, "listen", "--live", live,
                                 "--seconds", "4"], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
    time.sleep(1.5)
    r = spinn_host("--board", host, "inject", "--live", live, "3", "7")
    assert r.returncode == 0 and "injected 2 spikes into cmd" in r.stdout, r.stderr
    r = spinn_host("--board", host, "inject", "--live", live, "-", stdin="11\n12 13\n")
    assert r.returncode == 0 and "injected 3 spikes" in r.stdout, r.stderr
    out, err = listener.communicate(timeout=30)
    assert listener.returncode == 0, err
    heard = {tuple(ln.split()[1:]) for ln in out.splitlines()}
    assert {("out", "3"), ("out", "7"), ("out", "11"), ("out", "12"), ("out", "13")} <= heard
    r = spinn_host("--board", host, "ps")
    assert r.returncode == 0 and "RUN" in r.stdout and "app  30" in r.stdout, r.stdout
    r = spinn_host("--board", host, "routes", "0", "0")
    assert r.returncode == 0 and "entries on (0,0)" in r.stdout and "app  30" in r.stdout
    r = spinn_host("--board", host, "counters")
    assert r.returncode == 0 and "local_multicast" in r.stdout, r.stdout
    core = next(ln.split()[1] for ln in spinn_host("--board", host, "ps").stdout.splitlines()
                if "RUN" in ln)
    r = spinn_host("--board", host, "iobuf", "0", "0", core)
    assert r.returncode == 0 and r.stdout.strip(), r.stderr
    r = spinn_host("--board", host, "stop")
    assert r.returncode == 0 and "stopped app 30" in r.stdout


def test_failures_are_one_line_and_non_zero(tmp_path):
    # no board at the address (nothing listens: the port is unreachable)
    one_line_failure(spinn_host("--board", "127.0.0.250", "ps"), "no board at 127.0.0.250")
    # a missing and a malformed network file: nothing is started
    one_line_failure(spinn_host("--board", "127.0.0.250", "run", str(tmp_path / "none.toml")),
                     "none.toml", "cannot read")
    bad = tmp_path / "bad.toml"
    bad.write_text('[[population]]\nlabel = "a"\nmodel = "lif"\nsize = -3\n')
    one_line_failure(spinn_host("--board", "127.0.0.250", "run", str(bad)),
                     "bad.toml", "population[0]", "size must be a positive integer")
    # bad arguments
    r = spinn_host("run")
    assert r.returncode != 0 and len(r.stderr.strip().splitlines()) <= 2
    one_line_failure(spinn_host("inject", "1"), "inject needs --board")


def test_a_network_too_big_for_the_machine_is_refused(booted_board, tmp_path):
    big = tmp_path / "big.toml"
    big.write_text('[[population]]\nlabel = "a"\nmodel = "lif"\nsize = 20000\n')
    one_line_failure(spinn_host("--board", booted_board.host, "run", str(big)),
                     "needs 79 more cores", "the machine has")


@pytest.mark.parametrize("cmd", ["run", "load", "inject", "listen", "ps", "routes"])
def test_every_command_has_help(cmd):
    r = spinn_host(cmd, "--help")
    assert r.returncode == 0 and "usage" in r.stdout
