"""A board to talk to: ``--board HOST``, or a private emulator started for the
occasion and stopped afterwards (the brief's contract for every tool)."""
import contextlib
import signal
import socket
import subprocess
import sys
import threading
import time

from spinn_emu.consts import BOOT_PORT, SCP_PORT


class BoardStartError(Exception):
    pass


def free_loopback_host(first=2, last=254, prefix="127.0.0."):
    """The first loopback address whose SCP and boot ports are both free."""
    for i in range(first, last + 1):
        host = f"{prefix}{i}"
        socks = []
        try:
            for port in (SCP_PORT, BOOT_PORT):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind((host, port))
            return host
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise BoardStartError("no free loopback address for a private emulator")


def _die_with_parent():
    """Child side: the private board gets SIGTERM if its tool dies (PR_SET_PDEATHSIG)."""
    try:
        import ctypes
        ctypes.CDLL(None).prctl(1, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def private_emulator(host=None, booted=False, progress=print, workers=None, on_line=None,
                     threads=None):
    """Run ``spinn_emu boot`` for the duration of the block; yield its address
    (``host``, or the first free loopback address from 127.0.0.2). ``on_line``
    gets each line the board prints after it started."""
    host = host or free_loopback_host()
    cmd = [sys.executable, "-m", "spinn_emu", "boot", "--board", "spinn3", "--host", host]
    if booted:
        cmd.append("--booted")
    if workers:
        cmd += ["--workers", str(workers)]
    if threads:
        cmd += ["--threads", str(threads)]
    progress(f"starting a private emulated SpiNN-3 on {host} ...")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            preexec_fn=_die_with_parent)
    seen = []
    try:
        end = time.monotonic() + 60
        while time.monotonic() < end:
            line = proc.stdout.readline()
            if not line:
                break
            seen.append(line.strip())
            if "listening" in line:
                break
        else:
            raise BoardStartError("the emulator did not start within 60 s")
        if proc.poll() is not None:
            raise BoardStartError(seen[-1] if seen else "the emulator exited at start-up")
        # keep draining its output so a full pipe never blocks the board
        threading.Thread(target=lambda: [on_line and on_line(ln.rstrip()) for ln in proc.stdout],
                         daemon=True).start()
        yield host
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


@contextlib.contextmanager
def board(host=None, progress=print):
    """``host`` if given, else a private emulator."""
    if host:
        yield host
    else:
        with private_emulator(progress=progress) as h:
            yield h
