"""Replay the packet transcripts in tests/board/transcripts/ against a board.

Each transcript is a list of steps -- send these bytes, expect a reply that
matches these bytes (with wildcard nibbles where a field legitimately
varies), expect nothing within T seconds -- written by hand from
the project spec protocols.md. The format is described in docs/transcripts.md;
in short::

    transcript ver_root
      spec §3.4.1
      send 17893
        00 00                     # pad
        87 ff 00 ff ff ff 00 00   # flags tag dest_pc srce_pc dest_y dest_x srce_y srce_x
        00 00 01 00               # cmd_rc=CMD_VER seq=1
        00000000 00000000 00000000
      expect
        00 00 07 0? ff 00 00 00 00 00
        80 00 01 00 ...

One generic runner: every transcript gets a fresh UDP socket (bound to
127.0.0.1), so nothing is answered from another transcript's retry cache, and
the board is the module's shared booted board unless the transcript says
``board fresh`` (a booted board of its own) or ``board unbooted`` (an
unbooted one, for the boot protocol). The board is driven only over UDP.

A test at the end captures a short exchange with ``--pcap``, turns it into a
transcript with tests/board/pcap_to_transcript.py and replays that.
"""
from __future__ import annotations

import dataclasses
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import Board, new_host  # the conftest module pytest loaded (one address counter)

pytestmark = pytest.mark.board

HERE = Path(__file__).resolve().parent
TRANSCRIPT_DIR = HERE / "transcripts"
HOST_IP = "127.0.0.1"
DEFAULT_WAIT = 2.0
MIN_TRANSCRIPTS = 60


class TranscriptError(Exception):
    """A transcript file that does not follow docs/transcripts.md."""


# --------------------------------------------------------------------------
# parsing
# --------------------------------------------------------------------------
# Byte-level items of a send or expect body.
@dataclasses.dataclass(frozen=True)
class Lit:            # one byte; mask bit 1 = must match
    value: int
    mask: int = 0xFF


@dataclasses.dataclass(frozen=True)
class Var:            # $NAME or <name> or <name+OFFSET>: bytes known at run time
    name: str
    offset: int = 0


@dataclasses.dataclass(frozen=True)
class Capture:        # <name:N>: take N bytes of the reply as variable `name`
    name: str
    n: int


@dataclasses.dataclass
class Step:
    kind: str                     # send, send-again, expect, expect-none, sleep
    line: int
    port: int = 17893             # send: destination; expect: reply source port
    wait: float = DEFAULT_WAIT    # expect/expect-none/sleep
    items: list = dataclasses.field(default_factory=list)
    comments: list = dataclasses.field(default_factory=list)   # per body line, for reports


@dataclasses.dataclass
class Transcript:
    name: str
    path: Path
    line: int
    spec: str = ""
    fresh: bool = False
    unbooted: bool = False
    xfail: str = ""
    steps: list = dataclasses.field(default_factory=list)

    @property
    def ident(self):
        return f"{self.path.stem}:{self.name}"


_TOKEN = re.compile(r'"[^"]*"|\(|\)\*\d+|\)|<[^>]*>|\$[A-Z_]+|[0-9a-fA-F?]+|\S+')
_HEXRUN = re.compile(r"[0-9a-fA-F?]+")
RUNTIME_VARS = ("BOARD_IP", "HOST_IP", "HOST_PORT")


def _byte(tok, where):
    hi, lo = tok[0], tok[1]
    val = mask = 0
    for ch, shift in ((hi, 4), (lo, 0)):
        if ch != "?":
            val |= int(ch, 16) << shift
            mask |= 0xF << shift
    return Lit(val, mask)


def parse_body(text, where, allow_masks):
    """One body line -> list of items. `where` is "file:line" for errors."""
    out = []
    stack = [out]
    for tok in _TOKEN.findall(text):
        if tok.startswith('"'):
            stack[-1].extend(Lit(b) for b in tok[1:-1].encode("ascii"))
        elif tok == "(":
            stack.append([])
        elif tok.startswith(")"):
            if len(stack) == 1:
                raise TranscriptError(f"{where}: ')' without '('")
            group = stack.pop()
            n = int(tok[2:]) if tok.startswith(")*") else 1
            stack[-1].extend(group * n)
        elif tok.startswith("$"):
            if tok[1:] not in RUNTIME_VARS:
                raise TranscriptError(f"{where}: unknown variable {tok} (known: "
                                      + ", ".join("$" + v for v in RUNTIME_VARS) + ")")
            stack[-1].append(Var(tok[1:]))
        elif tok.startswith("<"):
            m = re.fullmatch(r"<([A-Za-z_]\w*)(?::(\d+)|([+-](?:0x[0-9a-fA-F]+|\d+)))?>", tok)
            if not m:
                raise TranscriptError(f"{where}: bad variable token {tok}")
            name, n, off = m.groups()
            if n is not None:
                if not allow_masks:
                    raise TranscriptError(f"{where}: captures <{name}:{n}> only go in expect bodies")
                stack[-1].append(Capture(name, int(n)))
            else:
                stack[-1].append(Var(name, int(off, 0) if off else 0))
        elif _HEXRUN.fullmatch(tok):
            if len(tok) % 2:
                raise TranscriptError(f"{where}: odd number of hex digits in {tok!r}")
            if "?" in tok and not allow_masks:
                raise TranscriptError(f"{where}: wildcards '?' only go in expect bodies")
            stack[-1].extend(_byte(tok[i:i + 2], where) for i in range(0, len(tok), 2))
        else:
            raise TranscriptError(f"{where}: cannot read {tok!r}")
    if len(stack) != 1:
        raise TranscriptError(f"{where}: '(' without ')*N'")
    return out


def _float(tok, where):
    try:
        return float(tok)
    except ValueError:
        raise TranscriptError(f"{where}: {tok!r} is not a number of seconds") from None


def parse_file(path):
    path = Path(path)
    transcripts = []
    cur = None
    step = None
    for lineno, raw in enumerate(path.read_text().splitlines(), 1):
        where = f"{path.name}:{lineno}"
        code, _, comment = raw.partition("#")
        words = code.split()
        if not words:
            continue
        head = words[0]
        if head == "transcript":
            if len(words) != 2:
                raise TranscriptError(f"{where}: 'transcript NAME'")
            cur = Transcript(words[1], path, lineno)
            if any(t.name == cur.name for t in transcripts):
                raise TranscriptError(f"{where}: transcript {cur.name} defined twice")
            transcripts.append(cur)
            step = None
            continue
        if cur is None:
            raise TranscriptError(f"{where}: text before the first 'transcript NAME'")
        if head == "spec":
            cur.spec = code.split(None, 1)[1].strip() if len(words) > 1 else ""
        elif head == "board":
            if words[1:] not in (["fresh"], ["unbooted"]):
                raise TranscriptError(f"{where}: 'board fresh' or 'board unbooted'")
            cur.fresh = True
            cur.unbooted = words[1] == "unbooted"
        elif head == "xfail":
            if len(words) < 2:
                raise TranscriptError(f"{where}: 'xfail REASON'")
            cur.xfail = raw.split(None, 1)[1].strip()
        elif head in ("send", "send-again"):
            step = Step(head, lineno)
            if len(words) > 2:
                raise TranscriptError(f"{where}: '{head} [PORT]'")
            if len(words) == 2:
                step.port = int(words[1])
            cur.steps.append(step)
        elif head == "expect":
            step = Step("expect", lineno)
            rest = words[1:]
            while rest:
                if rest[0] == "within" and len(rest) > 1:
                    step.wait = _float(rest[1], where)
                elif rest[0] == "from" and len(rest) > 1:
                    step.port = int(rest[1])
                else:
                    raise TranscriptError(f"{where}: 'expect [within SECONDS] [from PORT]'")
                rest = rest[2:]
            cur.steps.append(step)
        elif head in ("expect-none", "sleep"):
            if len(words) != 2:
                raise TranscriptError(f"{where}: '{head} SECONDS'")
            cur.steps.append(Step(head, lineno, wait=_float(words[1], where)))
            step = None
        else:
            if step is None:
                raise TranscriptError(f"{where}: bytes outside a send/expect step: {code.strip()!r}")
            items = parse_body(code, where, allow_masks=step.kind == "expect")
            step.items.extend(items)
            step.comments.append((len(step.items), comment.strip()))
    for t in transcripts:
        _check(t)
    return transcripts


def _check(t):
    where = f"{t.path.name}:{t.line} ({t.name})"
    if not any(s.kind.startswith("send") for s in t.steps):
        raise TranscriptError(f"{where}: no send step")
    for s in t.steps:
        if s.kind in ("send", "send-again", "expect") and not s.items:
            raise TranscriptError(f"{t.path.name}:{s.line}: empty {s.kind} body")
    # Identical SCP requests are answered from the retry cache (same socket, 3 s):
    # a transcript must say so explicitly with send-again. (Boot packets on 54321
    # carry no seq and repeat legitimately.)
    seen = {}
    for s in t.steps:
        if s.kind == "send" and s.port == 17893 and all(isinstance(i, Lit) for i in s.items):
            key = (s.port, bytes(i.value for i in s.items))
            if key in seen:
                raise TranscriptError(
                    f"{t.path.name}:{s.line}: same bytes as the send on line {seen[key]}; "
                    "give it its own seq, or write 'send-again' if the retry is the point")
            seen[key] = s.line


def load_all():
    out = []
    for path in sorted(TRANSCRIPT_DIR.glob("*.txt")):
        out.extend(parse_file(path))
    return out


# --------------------------------------------------------------------------
# replay
# --------------------------------------------------------------------------
def _var_bytes(var, env, where):
    if var.name not in env:
        raise TranscriptError(f"{where}: variable {var.name} used before it was captured")
    val = env[var.name]
    if var.offset:
        if len(val) != 4:
            raise TranscriptError(f"{where}: <{var.name}+N> needs a 4-byte variable")
        val = ((int.from_bytes(val, "little") + var.offset) & 0xFFFFFFFF).to_bytes(4, "little")
    return val


def build_send(step, env, where):
    out = bytearray()
    for it in step.items:
        out += bytes([it.value]) if isinstance(it, Lit) else _var_bytes(it, env, where)
    return bytes(out)


def match_reply(step, got, env, where):
    """-> None if `got` matches, else a message. Captures update `env`."""
    pos = 0
    pattern = []                  # (expected value, mask) per byte, for the report
    captures = {}
    ok = True
    for it in step.items:
        if isinstance(it, Capture):
            chunk = got[pos:pos + it.n]
            captures[it.name] = chunk
            pattern += [(None, 0)] * it.n
            if len(chunk) < it.n:
                ok = False
            pos += it.n
            continue
        lits = [it] if isinstance(it, Lit) else [Lit(b) for b in _var_bytes(it, {**env, **captures}, where)]
        for lit in lits:
            pattern.append((lit.value, lit.mask))
            if pos >= len(got) or (got[pos] & lit.mask) != (lit.value & lit.mask):
                ok = False
            pos += 1
    if ok and len(got) == len(pattern):
        env.update(captures)
        return None
    return (f"{where}: reply does not match ({len(got)} bytes, expected {len(pattern)})\n"
            + _diff(pattern, got))


def _diff(pattern, got):
    def fmt_exp(v, m):
        if v is None or m == 0:
            return "??"
        return "".join("?" if not (m >> s) & 0xF else f"{(v >> s) & 0xF:x}" for s in (4, 0))
    rows = []
    n = max(len(pattern), len(got))
    for start in range(0, n, 16):
        exp = " ".join(fmt_exp(*pattern[i]) if i < len(pattern) else "--"
                       for i in range(start, min(n, start + 16)))
        rcv = " ".join(f"{got[i]:02x}" if i < len(got) else "--"
                       for i in range(start, min(n, start + 16)))
        bad = "".join("^^ " if (i >= len(pattern) or i >= len(got)
                                or (got[i] & pattern[i][1]) != ((pattern[i][0] or 0) & pattern[i][1]))
                      else "   " for i in range(start, min(n, start + 16)))
        rows.append(f"  {start:3d} expected {exp}\n      got      {rcv}\n               {bad.rstrip()}")
    return "\n".join(rows)


def replay(t, board_ip):
    """Run transcript `t` against the board at `board_ip`; raise AssertionError on a mismatch."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((HOST_IP, 0))
        env = {"BOARD_IP": socket.inet_aton(board_ip), "HOST_IP": socket.inet_aton(HOST_IP),
               "HOST_PORT": sock.getsockname()[1].to_bytes(2, "little")}
        for s in t.steps:
            where = f"{t.path.name}:{s.line} ({t.name})"
            if s.kind.startswith("send"):
                sock.sendto(build_send(s, env, where), (board_ip, s.port))
            elif s.kind == "sleep":
                time.sleep(s.wait)
            elif s.kind == "expect":
                sock.settimeout(s.wait)
                try:
                    got, src = sock.recvfrom(4096)
                except (socket.timeout, ConnectionRefusedError):
                    raise AssertionError(f"{where}: no reply within {s.wait} s") from None
                assert src == (board_ip, s.port), \
                    f"{where}: reply came from {src}, not {(board_ip, s.port)} (protocols §1)"
                msg = match_reply(s, got, env, where)
                assert msg is None, msg
            elif s.kind == "expect-none":
                sock.settimeout(s.wait)
                try:
                    got, src = sock.recvfrom(4096)
                except (socket.timeout, ConnectionRefusedError):
                    continue
                raise AssertionError(f"{where}: expected no reply within {s.wait} s, got "
                                     f"{len(got)} bytes from {src}: {got.hex(' ')}")
    finally:
        sock.close()


# --------------------------------------------------------------------------
# tests
# --------------------------------------------------------------------------
ALL = load_all()


def start_board(tries=5, booted=True, **kw):
    """A Board on a fresh loopback address; another test run on this machine may hold
    an address already (EADDRINUSE), so move on to the next one."""
    for i in range(tries):
        try:
            return Board(new_host(), booted=booted, **kw)
        except RuntimeError as e:
            if "Address already in use" not in str(e) or i == tries - 1:
                raise


def _param(t):
    marks = [pytest.mark.xfail(reason=t.xfail, strict=True)] if t.xfail else []
    return pytest.param(t, id=t.ident, marks=marks)


def test_enough_transcripts():
    assert len(ALL) >= MIN_TRANSCRIPTS, f"only {len(ALL)} transcripts"
    assert len({t.ident for t in ALL}) == len(ALL)


@pytest.fixture(scope="module")
def shared_board():
    """The booted board the transcripts without a ``board`` line share (like
    conftest's booted_board, but moving on if another run holds the address)."""
    b = start_board()
    yield b
    assert b.stop() == 0, b.output()


@pytest.mark.parametrize("t", [_param(t) for t in ALL])
def test_transcript(t, shared_board):
    if t.fresh:
        b = start_board(booted=not t.unbooted)
        try:
            replay(t, b.host)
        finally:
            rc = b.stop()
        assert rc == 0, b.output()
    else:
        replay(t, shared_board.host)


# --- the format itself ---------------------------------------------------------
def test_parser_masks_groups_and_variables(tmp_path):
    p = tmp_path / "x.txt"
    p.write_text(
        "transcript a\n"
        "  send 54321\n"
        '    00 01 "AB" (ff)*3 <v+4>\n'
        "  expect within 0.5 from 54321\n"
        "    0? ?? 4142 <v:4> $HOST_PORT # comment\n"
        "  expect-none 0.1\n")
    (t,) = parse_file(p)
    send, exp, none = t.steps
    assert send.port == 54321 and exp.port == 54321 and exp.wait == 0.5 and none.wait == 0.1
    assert send.items[:7] == [Lit(0), Lit(1), Lit(0x41), Lit(0x42), Lit(0xFF), Lit(0xFF), Lit(0xFF)]
    assert send.items[7] == Var("v", 4)
    assert exp.items[:4] == [Lit(0, 0xF0), Lit(0, 0), Lit(0x41), Lit(0x42)]
    assert exp.items[4:] == [Capture("v", 4), Var("HOST_PORT")]
    env = {"HOST_PORT": b"\x34\x12"}
    assert match_reply(exp, bytes.fromhex("05 99 4142 10203040 3412"), env, "t") is None
    assert env["v"] == bytes.fromhex("10203040")
    assert build_send(send, env, "t")[-4:] == (0x40302010 + 4).to_bytes(4, "little")
    port = {"HOST_PORT": b"\x34\x12"}
    assert match_reply(exp, bytes.fromhex("15 99 4142 10203040 3412"), dict(port), "t") is not None
    assert match_reply(exp, bytes.fromhex("05 99 4142 10203040 3413"), dict(port), "t") is not None
    assert match_reply(exp, bytes.fromhex("05 99 4142 10203040 341200"), dict(port), "t") is not None


def test_parser_rejects_identical_sends(tmp_path):
    p = tmp_path / "x.txt"
    p.write_text("transcript a\n send\n  00 01\n send\n  00 01\n")
    with pytest.raises(TranscriptError, match="send-again"):
        parse_file(p)
    p.write_text("transcript a\n send\n  00 01\n send-again\n  00 01\n")
    assert len(parse_file(p)[0].steps) == 2


# --- pcap -> transcript -> replay ---------------------------------------------------
def test_pcap_capture_converts_and_replays(tmp_path):
    """Capture an exchange with --pcap, convert it with pcap_to_transcript.py,
    and replay the result against a different, fresh board."""
    from host_tools.transport import ScpConnection
    from spinn_emu.consts import ScpCmd

    cap = tmp_path / "cap.pcap"
    b = start_board(pcap=cap)
    try:
        with ScpConnection(b.host) as c:
            c.call(255, 255, 0, ScpCmd.CMD_VER, n_args=3)
            c.write(0, 0, 0x60380000, bytes(range(16)))
            assert c.read(0, 0, 0x60380000, 16) == bytes(range(16))
            c.call(1, 1, 0, ScpCmd.CMD_VER, n_args=3)
            c.call(0, 0, 0, ScpCmd.CMD_INFO, n_args=3)
            c.read(1, 0, 0xF5007F00, 4)
    finally:
        assert b.stop() == 0, b.output()
    out = tmp_path / "cap.txt"
    r = subprocess.run([sys.executable, str(HERE / "pcap_to_transcript.py"), str(cap), "-o", str(out)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    ts = parse_file(out)
    assert len(ts) == 1
    (t,) = ts
    assert sum(s.kind == "send" for s in t.steps) == 6
    assert sum(s.kind == "expect" for s in t.steps) == 6
    b2 = start_board()
    try:
        replay(t, b2.host)       # a different board address: $BOARD_IP must have been used
    finally:
        assert b2.stop() == 0, b2.output()
