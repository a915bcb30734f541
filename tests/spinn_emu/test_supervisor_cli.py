"""The ``spinn_emu`` command line, run as a user would (``python -m spinn_emu``).
No board is started: every command here exits before binding anything."""
import os
import subprocess
import sys

import pytest

from spinn_emu.core.aplx import build_image

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def run(*args, timeout=30):
    return subprocess.run([sys.executable, "-m", "spinn_emu", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def test_help():
    p = run("--help")
    assert p.returncode == 0, p.stderr
    for word in ("boot", "image"):
        assert word in p.stdout
    assert p.stderr == ""


def test_boot_help():
    p = run("boot", "--help")
    assert p.returncode == 0, p.stderr
    for opt in ("--host", "--booted", "--pcap", "--board", "--workers", "--threads",
                "mesh:WxH"):
        assert opt in p.stdout
    assert "127.0.0.2" in p.stdout            # the default (127.0.0.1 is "virtual" to spinnman)


def test_image_idle_writes_the_32_byte_descriptor(tmp_path):
    out = tmp_path / "idle.aplx"
    p = run("image", "idle", "-o", str(out))
    assert p.returncode == 0, p.stderr
    data = out.read_bytes()
    assert len(data) == 32
    assert data[:8] == b"SPNEMUAX"
    assert data[16:32].rstrip(b"\0") == b"idle"
    assert data == build_image("idle")


def _one_error_line(stderr):
    lines = [l for l in stderr.splitlines() if l.strip()]
    assert "Traceback" not in stderr
    errors = [l for l in lines if "error" in l.lower()]
    assert len(errors) == 1, stderr
    return errors[0], lines


def test_image_of_an_unknown_kernel(tmp_path):
    out = tmp_path / "x.aplx"
    p = run("image", "nosuch", "-o", str(out))
    assert p.returncode != 0
    line, lines = _one_error_line(p.stderr)
    assert len(lines) == 1                     # one line, nothing else
    assert "nosuch" in line
    assert not out.exists()


def test_image_to_an_unwritable_path(tmp_path):
    p = run("image", "idle", "-o", str(tmp_path / "no" / "such" / "dir" / "f"))
    assert p.returncode != 0
    _, lines = _one_error_line(p.stderr)
    assert len(lines) == 1


def test_boot_with_a_bad_host():
    p = run("boot", "--host", "notanip", timeout=20)
    assert p.returncode != 0
    line, _ = _one_error_line(p.stderr)
    assert "notanip" in line and "--host" in line
    assert "listening" not in p.stdout


def test_boot_with_an_unknown_board():
    p = run("boot", "--board", "spinn5", "--host", "127.0.0.9", timeout=20)
    assert p.returncode != 0
    line, lines = _one_error_line(p.stderr)
    assert len(lines) == 1
    assert "spinn5" in line
    assert "listening" not in p.stdout


@pytest.mark.parametrize("args, names", [
    (("--board", "mesh:0x3"), "mesh:0x3"),
    (("--board", "mesh:3"), "mesh:WxH"),
    (("--workers", "5"), "--workers"),
    (("--workers", "0"), "--workers"),
    (("--threads", "0"), "--threads"),
    (("--threads", "999"), "--threads"),
    (("--board", "mesh:3x1", "--workers", "4"), "1..3"),
])
def test_boot_with_a_bad_board_or_worker_count(args, names):
    p = run("boot", *args, "--host", "127.0.0.9", timeout=20)
    assert p.returncode != 0
    line, lines = _one_error_line(p.stderr)
    assert len(lines) == 1 and names in line, line
    assert "listening" not in p.stdout


@pytest.mark.parametrize("argv", [[], ["frobnicate"]])
def test_no_or_unknown_subcommand(argv):
    p = run(*argv)
    assert p.returncode != 0
    _one_error_line(p.stderr)
