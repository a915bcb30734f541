"""Shared fixtures: start an emulated board as a real client would find it.

``board`` / ``booted_board`` start ``python -m spinn_emu boot`` in a
subprocess on a fresh loopback address (127.0.0.10 and up), wait for its
"listening" line, and stop it with SIGTERM afterwards (asserting exit 0).
Tests talk to it only over UDP.
"""
import itertools
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

_next_addr = itertools.count(10)


def die_with_parent():
    """In the child before exec: SIGTERM it when the test process dies
    (PR_SET_PDEATHSIG), so a killed test run leaves no board behind."""
    import ctypes
    ctypes.CDLL(None).prctl(1, signal.SIGTERM, 0, 0, 0)
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class Board:
    def __init__(self, host, booted=True, pcap=None, extra=()):
        self.host = host
        cmd = [sys.executable, "-m", "spinn_emu", "boot", "--board", "spinn3", "--host", host]
        if booted:
            cmd.append("--booted")
        if pcap:
            cmd += ["--pcap", str(pcap)]
        cmd += list(extra)
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, cwd=ROOT, preexec_fn=die_with_parent)
        self.lines = []
        end = time.monotonic() + 60
        while time.monotonic() < end:
            line = self.proc.stdout.readline()
            if not line:
                break
            self.lines.append(line.rstrip())
            if "listening" in line:
                # keep draining the board's output, or a full pipe would block its chips
                self._drain = threading.Thread(target=self._read_rest, daemon=True)
                self._drain.start()
                return
        self.stop()
        raise RuntimeError("board did not start: " + " | ".join(self.lines))

    def _read_rest(self):
        for line in self.proc.stdout:
            self.lines.append(line.rstrip())

    def output(self):
        return "\n".join(self.lines)

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        drain = getattr(self, "_drain", None)
        if drain is not None:
            drain.join(5)
        else:
            self.lines += (self.proc.stdout.read() or "").splitlines()
        return self.proc.returncode


def new_host():
    """A loopback address no other board (e.g. a concurrent run) is using."""
    from host_tools.board import free_loopback_host
    return free_loopback_host(first=next(_next_addr) % 200 + 10)


@pytest.fixture(scope="module")
def booted_board():
    b = Board(new_host(), booted=True)
    yield b
    assert b.stop() == 0, b.output()


@pytest.fixture
def fresh_board():
    """A booted board private to one test."""
    b = Board(new_host(), booted=True)
    yield b
    assert b.stop() == 0, b.output()


@pytest.fixture
def unbooted_board():
    b = Board(new_host(), booted=False)
    yield b
    assert b.stop() == 0, b.output()
