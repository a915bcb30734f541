"""Shared fixtures: start an emulated board as a real client would find it.

:class:`Board` is the tests' one board launcher: ``python -m spinn_emu boot``
in a subprocess on a fresh loopback address (127.0.0.10 and up), its output in
a file (never a pipe nobody reads: a full pipe would block the board), with
``--workers`` from ``SPINN_EMU_TEST_WORKERS`` if set (``make test`` runs the
board and interop tests with the default workers and again with 4). It waits
for the "listening" line and stops the board with SIGTERM afterwards
(asserting exit 0). Tests talk to the board only over UDP; they look at its
processes only from outside (/proc, signals).
"""
import itertools
import os
import re
import signal
import subprocess
import sys
import tempfile
import time

import pytest

_next_addr = itertools.count(10)
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WORKERS = os.environ.get("SPINN_EMU_TEST_WORKERS")
# the fault tests kill one worker and expect the others' chips to answer: they need
# at least two, whatever the default (one on a 2-core machine)
FAULT_WORKERS = str(max(2, int(WORKERS or 0)))


def die_with_parent():
    """In the child before exec: SIGTERM it when the test process dies
    (PR_SET_PDEATHSIG), so a killed test run leaves no board behind."""
    import ctypes
    ctypes.CDLL(None).prctl(1, signal.SIGTERM, 0, 0, 0)


def pid_alive(pid):
    """Is process ``pid`` there and not a zombie (/proc/PID/stat)?"""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def board_command(host, booted=True, pcap=None, extra=(), workers=WORKERS):
    cmd = [sys.executable, "-m", "spinn_emu", "boot", "--host", host]
    if booted:
        cmd.append("--booted")
    if pcap:
        cmd += ["--pcap", str(pcap)]
    if workers and "--workers" not in extra:
        cmd += ["--workers", str(workers)]
    return cmd + list(extra)


class Board:
    def __init__(self, host, booted=True, pcap=None, extra=(), workers=WORKERS):
        self.host = host
        self.log = tempfile.NamedTemporaryFile("w+", prefix=f"emu-{host}-", suffix=".log",
                                               delete=False)
        self.proc = subprocess.Popen(board_command(host, booted, pcap, extra, workers),
                                     stdout=self.log, stderr=subprocess.STDOUT, cwd=ROOT,
                                     preexec_fn=die_with_parent)
        end = time.monotonic() + 60
        while time.monotonic() < end and self.proc.poll() is None:
            if "listening" in self.output():
                self._wait_for_workers()
                return
            time.sleep(0.02)
        self.stop()
        raise RuntimeError("board did not start: " + " | ".join(self.lines))

    @property
    def lines(self):
        return self.output().splitlines()

    def output(self):
        with open(self.log.name) as f:
            return f.read()

    def _wait_for_workers(self):
        m = re.search(r"on (\d+) workers", self.output())
        n = int(m.group(1)) if m else 0
        end = time.monotonic() + 5
        while len(self.workers()) < n and time.monotonic() < end:
            time.sleep(0.02)

    def workers(self):
        """{worker: (pid, [chips])} from the board's "worker W (pid P): chips ..." lines."""
        out = {}
        for m in re.finditer(r"worker (\d+) \(pid (\d+)\): chips (.*)", self.output()):
            chips = [(int(x), int(y)) for x, y in re.findall(r"\((\d+),(\d+)\)", m.group(3))]
            out[int(m.group(1))] = (int(m.group(2)), chips)
        return out

    def chip_pids(self):
        """{(x, y): pid of the worker process hosting that chip}."""
        return {c: pid for pid, chips in self.workers().values() for c in chips}

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        return self.proc.returncode

    def cleanup(self):
        self.log.close()
        try:
            os.unlink(self.log.name)
        except OSError:
            pass


def new_host():
    """A loopback address no other board (e.g. a concurrent run) is using."""
    from host_tools.board import free_loopback_host
    return free_loopback_host(first=next(_next_addr) % 200 + 10)


@pytest.fixture(scope="module")
def booted_board():
    b = Board(new_host(), booted=True)
    yield b
    assert b.stop() == 0, b.output()
    b.cleanup()


@pytest.fixture
def fresh_board():
    """A booted board private to one test (at least two workers: see FAULT_WORKERS)."""
    b = Board(new_host(), booted=True, workers=FAULT_WORKERS)
    yield b
    assert b.stop() == 0, b.output()
    b.cleanup()


@pytest.fixture
def unbooted_board():
    b = Board(new_host(), booted=False)
    yield b
    assert b.stop() == 0, b.output()
    b.cleanup()
