"""The board process's life cycle (issue 2): one 'listening' line, exit 0 on
SIGINT and SIGTERM with every worker process gone, workers that outlive a
killed supervisor exit by themselves, and a busy address is one clear error
line."""
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from host_tools.board import free_loopback_host
from tests.conftest import pid_alive as alive

pytestmark = pytest.mark.board
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def children(pid):
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
                if int(fields[1]) == pid:
                    out.append(int(d))
            except (OSError, IndexError):
                pass
    return out


def start(host, *extra):
    from tests.conftest import board_command
    p = subprocess.Popen(board_command(host, False, extra=extra),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    line = p.stdout.readline()
    return p, line


def n_workers(line):
    return int(re.search(r"on (\d+) workers", line).group(1))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_stops_every_chip_and_exits_0(sig):
    p, line = start(free_loopback_host(first=60))
    assert "listening" in line
    kids = children(p.pid)
    assert len(kids) == n_workers(line) >= 1
    p.send_signal(sig)
    assert p.wait(15) == 0
    time.sleep(0.2)
    assert not [k for k in kids if alive(k)]


def test_chips_exit_when_the_supervisor_is_killed():
    p, line = start(free_loopback_host(first=60))
    assert "listening" in line
    kids = children(p.pid)
    p.kill()
    p.wait()
    end = time.monotonic() + 5
    while time.monotonic() < end and any(alive(k) for k in kids):
        time.sleep(0.1)
    assert not [k for k in kids if alive(k)]


def test_a_busy_address_is_one_clear_line():
    host = free_loopback_host(first=60)
    a, line = start(host, "--booted")
    try:
        assert "listening" in line
        b = subprocess.run([sys.executable, "-m", "spinn_emu", "boot", "--host", host],
                           capture_output=True, text=True, cwd=ROOT, timeout=60)
        assert b.returncode != 0
        err = [ln for ln in (b.stdout + b.stderr).splitlines() if "error" in ln]
        assert len(err) == 1 and "Address already in use" in err[0], b.stdout + b.stderr
        assert "Traceback" not in b.stdout + b.stderr
    finally:
        a.send_signal(signal.SIGTERM)
        assert a.wait(15) == 0
