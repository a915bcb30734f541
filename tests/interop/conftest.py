"""Fixtures for the interop tests: real, unmodified spinnman and rig clients
against a freshly started emulator, over UDP only.

What lives here
---------------
* :func:`apply_rig_shims` -- rig 2.4.1 predates Python 3.11.  It calls
  ``inspect.getargspec`` (removed in 3.11) while its modules are being
  imported, and ``collections.Iterable`` (removed in 3.10) in
  ``MachineController.count_cores_in_state``.  The shims are applied when this
  conftest is imported, i.e. before pytest imports ``test_rig.py`` and so
  before anything imports rig.  They only add names that are missing.
* ``emulator`` (module scope) -- starts ``python -m spinn_emu boot --board
  spinn3 --host ADDR`` as a subprocess in a session of its own, waits for the
  word "listening" on its stdout, yields ``ADDR`` and on teardown sends it
  SIGTERM, then asserts that it exited with 0 and left no process behind.
  Each test module picks its own loopback address with a module attribute
  ``EMULATOR_HOST`` (Linux routes all of 127.0.0.0/8 to ``lo``), so the
  modules never share a board.  ``EMULATOR_ARGS`` adds CLI arguments.
* ``spinnman_writer`` (module scope) -- the spinnman configuration.  See
  :func:`spinnman_writer` for how it is loaded without touching ``$HOME``.
* ``spinn_emu_cli`` / ``idle_image`` -- run the emulator's CLI to
  completion; ``idle_image`` is the file written by ``spinn_emu image idle
  -o FILE``, which both clients load as an application binary.
* ``deadline`` -- a context manager factory that raises
  :class:`InteropTimeout` in the main thread after N seconds; both clients
  have loops that never give up (spinnman polls CMD_VER forever while the
  board says "still booting"), and no pytest-timeout plugin is installed.

Environment variables
---------------------
``SPINN_EMU_INTEROP_PCAP_DIR``
    If set, every emulator is started with ``--pcap DIR/<host>.pcap``, so the
    UDP traffic of a failing run can be inspected afterwards.

The emulator's stdout/stderr always go to files under pytest's
``tmp_path_factory`` directory (``emu-<host>*``); their tails are attached to
the report of every failing test.
"""
from __future__ import annotations

import collections
import collections.abc
import contextlib
import inspect
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Dict, Iterator, List, Optional, Sequence, Set, Tuple

import pytest


# --------------------------------------------------------------------------
# rig 2.4.1 on Python 3.11
# --------------------------------------------------------------------------
def apply_rig_shims() -> None:
    """Make rig 2.4.1 importable and usable on Python 3.11.

    * ``rig/utils/docstrings.py`` (``add_signature_to_docstring``) and
      ``rig/utils/contexts.py`` (``ContextMixin.use_contextual_arguments``)
      unpack ``args, varargs, keywords, defaults = inspect.getargspec(f)``
      at import time of ``rig.machine_control``.  ``getfullargspec`` gives
      the same first four fields (``varkw`` for ``keywords``).
    * ``rig/machine_control/machine_controller.py``
      (``count_cores_in_state``) tests ``isinstance(state,
      collections.Iterable)``.
    """
    if not hasattr(inspect, "getargspec"):
        def getargspec(func):  # pragma: no cover - trivial
            spec = inspect.getfullargspec(func)
            return (spec.args, spec.varargs, spec.varkw, spec.defaults)
        inspect.getargspec = getargspec  # type: ignore[attr-defined]
    for name in ("Iterable", "Mapping", "MutableMapping", "Sequence",
                 "Callable"):
        if not hasattr(collections, name):
            setattr(collections, name, getattr(collections.abc, name))


apply_rig_shims()


# --------------------------------------------------------------------------
# Constants
# --------------------------------------------------------------------------
#: The repository root (``tests/interop/conftest.py`` -> ``.``).  The
#: emulator runs with it as cwd and on ``PYTHONPATH``, so ``python -m
#: spinn_emu`` works from the venv whether or not the project has been
#: ``pip install -e``'d.
REPO_ROOT = Path(__file__).resolve().parents[2]

#: How long the emulator may take to print "listening".
LISTEN_TIMEOUT = 60.0
#: How long it may take to exit after SIGTERM.
STOP_TIMEOUT = 30.0
#: After the emulator has exited, how long its children may take to vanish
#: (they are reparented and reaped asynchronously).
LEFTOVER_GRACE = 2.0

PCAP_DIR_ENV = "SPINN_EMU_INTEROP_PCAP_DIR"


# --------------------------------------------------------------------------
# Deadlines
# --------------------------------------------------------------------------
class InteropTimeout(BaseException):
    """Raised by :func:`deadline` when a client call takes too long.

    A ``BaseException`` so that the clients' ``except Exception`` retry and
    wrapping code cannot swallow it (pytest reports it as a failure).
    """


@contextlib.contextmanager
def deadline(seconds: float, what: str = "interop step") -> Iterator[None]:
    """Raise :class:`InteropTimeout` in the main thread after ``seconds``.

    Uses ``SIGALRM``/``setitimer``, which interrupts blocking ``recv`` calls
    in the clients.  Outside the main thread it is a no-op.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _alarm(signum, frame):
        raise InteropTimeout(f"{what} did not finish within {seconds:g} s")

    old_handler = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old_handler)


@pytest.fixture(scope="session", name="deadline")
def deadline_fixture():
    """The :func:`deadline` context manager, for test modules."""
    return deadline


# --------------------------------------------------------------------------
# /proc helpers (Linux)
# --------------------------------------------------------------------------
def _proc_stat(pid: int) -> Optional[Tuple[str, int, int, int]]:
    """(state, ppid, session id, start time) of ``pid``, or None if gone."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            data = f.read().decode("ascii", "replace")
    except OSError:
        return None
    # comm may contain spaces and parentheses: split after the last ')'.
    fields = data[data.rindex(")") + 2:].split()
    # fields[0] = state (3rd field of stat), [1] = ppid, [3] = session,
    # [19] = starttime (22nd field).
    return fields[0], int(fields[1]), int(fields[3]), int(fields[19])


def _all_pids() -> List[int]:
    return [int(name) for name in os.listdir("/proc") if name.isdigit()]


def _descendants(root: int) -> Dict[int, int]:
    """{pid: start time} of every live descendant of ``root``."""
    children: Dict[int, List[int]] = collections.defaultdict(list)
    starts: Dict[int, int] = {}
    for pid in _all_pids():
        st = _proc_stat(pid)
        if st is None:
            continue
        children[st[1]].append(pid)
        starts[pid] = st[3]
    found: Dict[int, int] = {}
    todo = [root]
    while todo:
        for child in children.get(todo.pop(), ()):
            if child not in found:
                found[child] = starts[child]
                todo.append(child)
    return found


def _alive(pid: int, start: Optional[int] = None) -> bool:
    st = _proc_stat(pid)
    if st is None or st[0] in ("Z", "X"):
        return False
    return start is None or st[3] == start


# --------------------------------------------------------------------------
# The emulator subprocess
# --------------------------------------------------------------------------
def _cli_env() -> Dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        p for p in (str(REPO_ROOT), env.get("PYTHONPATH")) if p)
    return env


def emulator_command(host: str, extra_args: Sequence[str] = ()) -> List[str]:
    """The documented CLI, run with this interpreter (the venv's), as the tests'
    one launcher builds it (``--workers`` from SPINN_EMU_TEST_WORKERS)."""
    from tests.conftest import board_command
    return board_command(host, booted=False, extra=("--board", "spinn3", *extra_args))


class EmulatorProcess:
    """One ``spinn_emu boot`` subprocess and what it printed."""

    def __init__(self, host: str, log_dir: Path,
                 extra_args: Sequence[str] = ()):
        self.host = host
        self.log_dir = log_dir
        self.args = emulator_command(host, extra_args)
        self.stdout_path = log_dir / "stdout.log"
        self.stderr_path = log_dir / "stderr.log"
        self.proc: Optional[subprocess.Popen] = None
        self.children: Dict[int, int] = {}
        self.returncode: Optional[int] = None

    # -- start ---------------------------------------------------------
    def start(self, timeout: float = LISTEN_TIMEOUT) -> None:
        env = _cli_env()
        env["PYTHONUNBUFFERED"] = "1"
        with open(self.stdout_path, "wb") as out, \
                open(self.stderr_path, "wb") as err:
            self.proc = subprocess.Popen(
                self.args, cwd=REPO_ROOT, env=env, stdin=subprocess.DEVNULL,
                stdout=out, stderr=err, start_new_session=True)
        end = time.monotonic() + timeout
        while True:
            if "listening" in self.stdout():
                self.children.update(_descendants(self.proc.pid))
                return
            rc = self.proc.poll()
            if rc is not None:
                raise RuntimeError(
                    f"emulator exited with {rc} before printing 'listening'"
                    f"\n$ {' '.join(self.args)}\n{self.logs_tail()}")
            if time.monotonic() > end:
                self.kill()
                raise RuntimeError(
                    f"emulator did not print 'listening' within {timeout} s"
                    f"\n$ {' '.join(self.args)}\n{self.logs_tail()}")
            time.sleep(0.05)

    # -- logs ----------------------------------------------------------
    def stdout(self) -> str:
        return self.stdout_path.read_text(errors="replace")

    def stderr(self) -> str:
        return self.stderr_path.read_text(errors="replace")

    def logs_tail(self, n_chars: int = 4000) -> str:
        return (f"--- emulator stdout ({self.stdout_path}) ---\n"
                f"{self.stdout()[-n_chars:]}\n"
                f"--- emulator stderr ({self.stderr_path}) ---\n"
                f"{self.stderr()[-n_chars:]}")

    # -- stop ----------------------------------------------------------
    def session_members(self) -> Set[int]:
        """Live processes still in the emulator's session (its pid)."""
        assert self.proc is not None
        sid = self.proc.pid
        members = set()
        for pid in _all_pids():
            st = _proc_stat(pid)
            if st is not None and st[2] == sid and st[0] not in ("Z", "X"):
                members.add(pid)
        return members

    def leftovers(self) -> Set[int]:
        """Processes started by the emulator that are still running."""
        assert self.proc is not None
        left = {pid for pid, start in self.children.items()
                if _alive(pid, start)}
        return left | (self.session_members() - {self.proc.pid})

    def stop(self, timeout: float = STOP_TIMEOUT) -> Tuple[Optional[int],
                                                           Set[int]]:
        """SIGTERM, wait, then report (exit code or None, leftover pids).

        Leftovers and a process that ignores SIGTERM are killed one by one
        (only processes this fixture started, directly or through the
        emulator) so that nothing survives the test session.
        """
        assert self.proc is not None
        if self.proc.poll() is None:
            self.children.update(_descendants(self.proc.pid))
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.returncode = self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.returncode = None
                self.kill()
        else:
            self.returncode = self.proc.returncode
        end = time.monotonic() + LEFTOVER_GRACE
        left = self.leftovers()
        while left and time.monotonic() < end:
            time.sleep(0.1)
            left = self.leftovers()
        for pid in left:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
        return self.returncode, left

    def kill(self) -> None:
        """SIGKILL the emulator and its known children, one pid at a time."""
        assert self.proc is not None
        self.children.update(_descendants(self.proc.pid))
        for pid, start in list(self.children.items()):
            if _alive(pid, start):
                with contextlib.suppress(OSError):
                    os.kill(pid, signal.SIGKILL)
        if self.proc.poll() is None:
            self.proc.kill()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(10)


def run_spinn_emu(*args: str, timeout: float = 120.0
                  ) -> subprocess.CompletedProcess:
    """Run ``python -m spinn_emu ARGS`` to completion; fail on non-zero."""
    cmd = [sys.executable, "-m", "spinn_emu", *args]
    try:
        done = subprocess.run(
            cmd, cwd=REPO_ROOT, env=_cli_env(), stdin=subprocess.DEVNULL,
            capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f"$ {' '.join(cmd)} took more than {timeout} s\n"
                    f"{exc.stdout}\n{exc.stderr}", pytrace=False)
    if done.returncode != 0:
        pytest.fail(f"$ {' '.join(cmd)} exited with {done.returncode}\n"
                    f"--- stdout ---\n{done.stdout}\n"
                    f"--- stderr ---\n{done.stderr}", pytrace=False)
    return done


@pytest.fixture(scope="session")
def spinn_emu_cli():
    """:func:`run_spinn_emu`: runs the emulator's CLI, e.g. ``image idle -o
    FILE``."""
    return run_spinn_emu


@pytest.fixture(scope="module")
def idle_image(spinn_emu_cli, tmp_path_factory) -> Path:
    """An application image of the ``idle`` kernel, written by
    ``spinn_emu image idle -o FILE``."""
    path = tmp_path_factory.mktemp("image") / "idle.aplx"
    spinn_emu_cli("image", "idle", "-o", str(path))
    assert path.is_file() and path.stat().st_size > 0, (
        f"spinn_emu image idle -o {path} wrote no file")
    return path


#: Running emulators by test-module node id, for the failure reports.
_RUNNING: Dict[str, EmulatorProcess] = {}


@pytest.fixture(scope="module")
def emulator(request, tmp_path_factory) -> Iterator[str]:
    """A fresh, unbooted emulated SpiNN-3 for this test module.

    Yields the host address (``request.module.EMULATOR_HOST``).  Teardown
    asserts a clean shutdown: exit code 0 after SIGTERM and no leftover
    child processes.
    """
    host = getattr(request.module, "EMULATOR_HOST", None)
    if not host:
        raise pytest.UsageError(
            f"{request.module.__name__} must define EMULATOR_HOST")
    extra = list(getattr(request.module, "EMULATOR_ARGS", ()))
    pcap_dir = os.environ.get(PCAP_DIR_ENV)
    if pcap_dir:
        Path(pcap_dir).mkdir(parents=True, exist_ok=True)
        extra += ["--pcap", str(Path(pcap_dir).resolve() / f"{host}.pcap")]
    emu = EmulatorProcess(host, tmp_path_factory.mktemp(f"emu-{host}"), extra)
    error = None
    try:
        emu.start()
    except RuntimeError as exc:
        error = str(exc)
    if error is not None:
        pytest.fail(error, pytrace=False)
    _RUNNING[request.node.nodeid] = emu
    try:
        yield host
    finally:
        _RUNNING.pop(request.node.nodeid, None)
        rc, left = emu.stop()
    assert rc is not None, (
        f"emulator did not exit within {STOP_TIMEOUT} s of SIGTERM "
        f"(killed)\n{emu.logs_tail()}")
    assert rc == 0, (
        f"emulator exited with {rc} after SIGTERM\n{emu.logs_tail()}")
    assert not left, (
        f"emulator left processes running after exit: {sorted(left)} "
        f"(killed)\n{emu.logs_tail()}")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Attach the emulator's output to the report of a failing test."""
    outcome = yield
    report = outcome.get_result()
    if not report.failed:
        return
    module = item.getparent(pytest.Module)
    emu = _RUNNING.get(module.nodeid) if module is not None else None
    if emu is not None:
        report.sections.append(
            (f"emulator {emu.host} (pid {emu.proc.pid if emu.proc else '?'})",
             emu.logs_tail()))


# --------------------------------------------------------------------------
# spinnman configuration
# --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def spinnman_writer(tmp_path_factory):
    """Configure spinnman 1!7.4.1 for a SpiNN-3 without reading or writing
    any file outside pytest's temporary directory.

    How spinnman normally finds its configuration (SpiNNUtilities
    ``spinn_utilities.config_holder`` / ``conf_loader``): a front end calls
    ``set_cfg_files(NAME, defaults)`` -- ``spinnman.spinnman_script.setup``
    uses ``NAME = "spinnman.cfg"``, sPyNNaker ``spynnaker.cfg``.
    ``load_config`` then reads the packaged defaults, one user file
    ``.NAME`` from ``appdirs.site_config_dir()``, ``appdirs.user_config_dir()``
    or ``~`` (a front end with a template *writes* ``~/.NAME`` if none
    exists), and last ``./NAME`` in the current directory.

    Here we do what ``spinnman.config_setup.unittest_setup()`` does
    (``clear_cfg_files(True)``, ``add_spinnman_cfg()``,
    ``SpiNNManDataWriter.mock()``) but keep the writer: with no cfg file
    name registered, only the packaged defaults of SpiNNUtilities,
    SpiNNMachine and SpiNNMan are read, so no user's ``~/.spinnaker.cfg`` or
    cwd file can change the test, and nothing is written.  Then
    ``[Machine] version = 3`` is set in memory (SpiNN-3; without it
    ``version_factory`` raises "No version").  The cwd is a fresh temporary
    directory while the module runs, in case anything writes relative
    paths.

    The writer is mocked, so ``SpiNNManDataView.get_machine()`` would invent
    a virtual 8x8 machine; the tests therefore call
    ``writer.set_machine(txrx.get_machine_details())`` (as FEC does) before
    anything that asks the data view for the machine
    (``get_core_state_count``, ``get_cpu_infos`` without subsets, ...).
    """
    from spinn_utilities.config_holder import clear_cfg_files, set_config
    from spinnman.config_setup import add_spinnman_cfg
    from spinnman.data.spinnman_data_writer import SpiNNManDataWriter

    run_dir = tmp_path_factory.mktemp("spinnman-cwd")
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(run_dir)
        clear_cfg_files(True)
        add_spinnman_cfg()
        writer = SpiNNManDataWriter.mock()
        set_config("Machine", "version", "3")
        try:
            yield writer
        finally:
            # Back to the state of a fresh import: no machine, no config.
            writer.clear_machine()
            clear_cfg_files(False)
