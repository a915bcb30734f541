"""``spinn_host``: the host toolchain for a SpiNNaker board, over UDP only.

Without ``--board HOST`` each command starts a private emulated board and
stops it afterwards. Network files: docs/network_files.md; examples/*.toml.
"""
import contextlib
import sys
import time

import numpy as np

from spinn_emu.cliutil import OneLineParser
from spinn_emu.consts import RTR_DIAG_COUNTERS, VCPU_BASE, VCPU_SIZE, Signal
from spinn_emu.protocol.structs import VCPU_OFF_APP_ID, VCPU_OFF_APP_NAME

from host_tools.board import BoardStartError, board
from host_tools.netfile import NetworkFileError
from host_tools.network import NetworkError
from host_tools.transport import ScpConnection, ScpError

APP_ID = 30
IDLE = 15                               # CpuState.CPU_STATE_IDLE
LIVE_FILE = "spinn_host_live.json"      # the live endpoints `load` writes
#: the router's 16 diagnostic counters as SARK sets them up (spinnman router_diagnostics)
COUNTERS = ("local_multicast", "external_multicast", "local_p2p", "external_p2p",
            "local_nn", "external_nn", "local_fr", "external_fr", "dropped_multicast",
            "dropped_p2p", "dropped_nn", "dropped_fr", "counter12", "counter13",
            "counter14", "counter15")
LINK_NAMES = ("E", "NE", "N", "W", "SW", "S")
CPU_STATES = ("DEAD", "PWRDN", "RTE", "WDOG", "INIT", "READY", "C_MAIN", "RUN", "SYNC0",
              "SYNC1", "PAUSE", "FINISHED", "12", "13", "14", "IDLE")


class CliError(Exception):
    """A failure the user can fix; printed as one line."""


def _progress(text):
    print(f"spinn_host: {text}", file=sys.stderr, flush=True)


def _booted(host):
    from host_tools.boot import boot
    return boot(host, progress=_progress)


@contextlib.contextmanager
def _connected(args):
    """(host, SCP connection) to the booted board of ``--board`` (or a private one)."""
    with board(args.board, _progress) as host:
        _booted(host)
        with ScpConnection(host) as conn:
            yield host, conn


def cmd_info(args):
    from host_tools.machine import discover
    with board(args.board, _progress) as host:
        x, y, name, ver = _booted(host)
        with ScpConnection(host) as conn:
            chips = discover(conn)
        print(f"{name} {ver} on {host}, boot chip ({x},{y}), {len(chips)} chips")
        for (cx, cy), c in sorted(chips.items()):
            idle = sum(1 for s in c.core_states[1:] if s == 15)
            print(f"  ({cx},{cy}) cores {c.n_cores} ({idle} idle) links "
                  f"{','.join(map(str, c.links))} sdram {c.largest_sdram_block} "
                  f"router {c.largest_rtr_block}{' ethernet ' + c.ip if c.ethernet else ''}")
    return 0


def _map(conn, net, args, run_ticks):
    from host_tools.machine import discover, discover_machine
    from host_tools.mapping import map_network
    from spinn_emu.protocol import regions as L
    machine = discover_machine(conn)
    infos = discover(conn)
    t0 = time.monotonic()
    pacing = L.PACING_REAL_TIME if getattr(args, "realtime", False) else L.PACING_FAST
    m = map_network(net, machine, run_ticks=run_ticks, pacing=pacing, placer=args.placer,
                    router_entries={c: i.largest_rtr_block for c, i in infos.items()},
                    sdram={c: i.largest_sdram_block for c, i in infos.items()},
                    busy_cores={c: [p for p, st in enumerate(i.core_states)
                                    if p and st != IDLE] for c, i in infos.items()})
    _progress(f"mapped {sum(p.size for p in net.populations)} neurons, {m.n_synapses} "
              f"synapses onto {len(m.slices)} cores of {len(machine.chips)} chips in "
              f"{time.monotonic() - t0:.1f} s")
    return net, m


def _network(path):
    """The network file, read before any board is touched."""
    from host_tools.netfile import load_network
    return load_network(path)


def cmd_run(args):
    from host_tools import application as app
    ticks = args.ms
    if ticks < 1:
        raise CliError(f"--ms {ticks}: the run needs at least 1 ms")
    net = _network(args.network)
    with board(args.board, _progress) as host:
        _booted(host)
        with ScpConnection(host) as conn:
            net, m = _map(conn, net, args, ticks)
            n = app.load(conn, m, APP_ID, _progress)
            _progress(f"running {ticks} ms ({'real time' if args.realtime else 'fast'})")
            t0 = time.monotonic()
            app.run(conn, m, APP_ID, n, ticks)
            wall = time.monotonic() - t0
            _progress("extracting recordings")
            out = {}
            for p in net.populations:
                if "spikes" in p.record:
                    out[f"spikes_{p.label}"] = app.spikes(conn, m, p.label)
                for var in ("v", "gsyn_exc", "gsyn_inh"):
                    if var in p.record:
                        t, ids, vals = app.matrix(conn, m, p.label, var)
                        out[f"{var}_{p.label}"] = vals
                        out[f"{var}_{p.label}_ids"] = ids
                        out[f"{var}_{p.label}_times"] = t
            prov = app.provenance(conn, m)
            from host_tools import controller as ctl
            ctl.stop_application(conn, APP_ID)
    print(f"ran {ticks} ms of {args.network} in {wall:.2f} s wall")
    for p in net.populations:
        sp = out.get(f"spikes_{p.label}")
        if sp is not None:
            n_rec = p.recorded("spikes").size
            rate = len(sp) / max(n_rec, 1) / (ticks / 1000.0)
            print(f"  {p.label}: {len(sp)} spikes from {n_rec} recorded neurons "
                  f"({rate:.1f} Hz mean)")
    for line in app.provenance_warnings(prov):
        print(f"  {line}")
    if args.out:
        np.savez_compressed(args.out, **out)
        print(f"  recordings written to {args.out}")
    if args.plot:
        from host_tools import plotting
        pops = [(p.label, p.size, [(int(t), int(i)) for i, t in out[f"spikes_{p.label}"]])
                for p in net.populations if f"spikes_{p.label}" in out]
        fig = plotting.raster(pops, ticks, title=f"{args.network}: {ticks} ms")
        plotting.save(fig, args.plot)
        print(f"  raster written to {args.plot}")
    return 0


def cmd_load(args):
    from host_tools import application as app
    from host_tools import controller as ctl
    from host_tools.live import LiveEndpoints
    net = _network(args.network)
    with board(args.board, _progress) as host:
        _booted(host)
        with ScpConnection(host) as conn:
            net, m = _map(conn, net, args, args.ms or 0)
            n = app.load(conn, m, APP_ID, _progress)
            ep = LiveEndpoints.of(m)
            ep.set_reverse_tags(conn)
            ep.save(args.live)
            if args.output_to and ep.live_tag is not None:
                ip, _, port = args.output_to.rpartition(":")
                try:
                    ctl.iptag_set(conn, ep.live_tag, ip, int(port), strip=True)
                except ValueError:
                    raise CliError(f"--output-to {args.output_to!r}: expected IP:PORT") from None
                print(f"live output to {args.output_to} (raw EIEIO)")
            for label, (port, _tag, size, (x, y, p)) in ep.injectors.items():
                print(f"live input {label}: {size} ids, raw EIEIO to {host}:{port} "
                      f"(core {x},{y},{p})")
            if ep.outputs:
                print(f"live output: {', '.join(sorted({o[0] for o in ep.outputs}))} "
                      f"through IP tag {ep.live_tag} (spinn_host --board {host} listen)")
            ctl.send_signal(conn, Signal.SIG_SYNC0, APP_ID)
            print(f"started app {APP_ID} on {host}: {n} cores; endpoints in {args.live}")
            if not args.board:
                # a private board lives only as long as this command: run it out
                _progress("private board: running until --ms elapses or Ctrl-C")
                time.sleep(args.ms / 1000.0 + 0.5 if args.ms else 1e9)
    return 0


def _endpoints(args):
    from host_tools.live import LiveEndpoints
    try:
        return LiveEndpoints.load(args.live)
    except (OSError, ValueError, KeyError) as e:
        raise CliError(f"{args.live}: no live endpoints ({getattr(e, 'strerror', None) or e}); "
                       "run `spinn_host load NET.toml` first") from None


def cmd_inject(args):
    from host_tools.live import LiveConnection
    if not args.board:
        raise CliError("inject needs --board HOST (the board running the loaded network)")
    ep = _endpoints(args)
    pop = args.pop or (next(iter(ep.injectors)) if len(ep.injectors) == 1 else None)
    if pop not in ep.injectors:
        raise CliError(f"--pop: choose one of {', '.join(ep.injectors) or 'no injectors'}")
    with LiveConnection(args.board, ep, set_tags=False) as live:
        if args.ids == ["-"]:
            n = 0
            for line in sys.stdin:
                ids = [int(v) for v in line.split()]
                if ids:
                    live.send(pop, ids)
                    n += len(ids)
        else:
            ids = [int(v) for v in args.ids]
            live.send(pop, ids)
            n = len(ids)
    print(f"injected {n} spikes into {pop}")
    return 0


def cmd_listen(args):
    from host_tools.live import LiveConnection
    if not args.board:
        raise CliError("listen needs --board HOST (the board running the loaded network)")
    ep = _endpoints(args)
    with LiveConnection(args.board, ep, set_tags=True) as live:
        # only the output tag is re-pointed at us; the injectors' tags are set again too,
        # which is harmless
        end = time.monotonic() + args.seconds if args.seconds else None
        try:
            while end is None or time.monotonic() < end:
                for label, nrn, t in live.receive(0.1):
                    if args.pop is None or label == args.pop:
                        print(f"{t} {label} {nrn}", flush=True)
        except KeyboardInterrupt:
            pass
    return 0


def cmd_ps(args):
    from host_tools.machine import discover
    with _connected(args) as (host, conn):
        for (x, y), c in sorted(discover(conn).items()):
            busy = [(p, s) for p, s in enumerate(c.core_states) if p and s != IDLE]
            print(f"({x},{y}): {len(busy)} busy of {c.n_cores - 1} application cores")
            for p, s in busy:
                vcpu = VCPU_BASE + VCPU_SIZE * p
                app_id = conn.read(x, y, vcpu + VCPU_OFF_APP_ID, 1)[0]
                name = conn.read(x, y, vcpu + VCPU_OFF_APP_NAME, 16)
                name = name.split(b"\0")[0].decode("ascii", "replace")
                print(f"  core {p:2d} {CPU_STATES[s] if s < 16 else s:8s} app {app_id:3d} "
                      f"{name}")
    return 0


def cmd_iobuf(args):
    from host_tools.controller import read_iobuf
    with _connected(args) as (host, conn):
        sys.stdout.write(read_iobuf(conn, args.x, args.y, args.p))
    return 0


def cmd_routes(args):
    from host_tools.controller import read_routes
    with _connected(args) as (host, conn):
        entries = read_routes(conn, args.x, args.y)
        for i, (key, mask, route, app_id) in enumerate(entries):
            links = " ".join(LINK_NAMES[l] for l in range(6) if route >> l & 1)
            cores = [p for p in range(18) if route >> (6 + p) & 1]
            print(f"{i:4d} key 0x{key:08x} mask 0x{mask:08x} app {app_id:3d} "
                  f"links {links or '-'} cores {','.join(map(str, cores)) or '-'}")
        print(f"{len(entries)} entries on ({args.x},{args.y})")
    return 0


def cmd_counters(args):
    from host_tools.machine import discover
    with _connected(args) as (host, conn):
        for (x, y) in sorted(discover(conn)):
            w = np.frombuffer(conn.read(x, y, RTR_DIAG_COUNTERS, 64), "<u4")
            shown = ", ".join(f"{n} {v}" for n, v in zip(COUNTERS[:12], w.tolist()) if v)
            print(f"({x},{y}): {shown or 'all zero'}")
    return 0


def cmd_stop(args):
    from host_tools import controller as ctl
    with _connected(args) as (host, conn):
        ctl.stop_application(conn, args.app_id)
    print(f"stopped app {args.app_id}")
    return 0


def main(argv=None):
    ap = OneLineParser(prog="spinn_host", description=__doc__)
    ap.add_argument("--board", metavar="HOST", help="address of a booted or unbooted board")
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("info", help="boot the board if needed and describe it").set_defaults(
        fn=cmd_info)

    def mapped(name, fn, help_text):
        p = sub.add_parser(name, help=help_text)
        p.add_argument("network", metavar="NET.toml")
        p.add_argument("--placer", choices=("spread", "fill"), default="spread",
                       help="spread slices over the chips (default) or fill chips in turn")
        p.set_defaults(fn=fn)
        return p

    p = mapped("run", cmd_run, "map, load, run, extract and report a network")
    p.add_argument("--ms", type=int, default=1000, help="biological ms to run (default 1000)")
    pace = p.add_mutually_exclusive_group()
    pace.add_argument("--realtime", action="store_true", help="1 ms per tick of wall time")
    pace.add_argument("--fast", action="store_true", help="as fast as possible (default)")
    p.add_argument("--out", metavar="RUN.npz", help="write the recordings here")
    p.add_argument("--plot", metavar="FILE.png", help="draw a spike raster here")
    p = mapped("load", cmd_load, "map, load and start a network (runs until --ms or stop)")
    p.add_argument("--ms", type=int, default=0, help="run length (default: until stopped)")
    p.set_defaults(realtime=True)        # a loaded network runs as the board would: paced
    p.add_argument("--live", metavar="FILE", default=LIVE_FILE,
                   help=f"write the live endpoints here (default {LIVE_FILE})")
    p.add_argument("--output-to", metavar="IP:PORT",
                   help="point the live output's IP tag at this UDP address (any client)")
    p = sub.add_parser("inject", help="send spikes to a live injector of a loaded network")
    p.add_argument("ids", nargs="+", metavar="ID", help="neuron ids, or - to read lines of "
                                                        "ids from stdin")
    p.add_argument("--pop", help="the injector population (needed if there are several)")
    p.add_argument("--live", metavar="FILE", default=LIVE_FILE)
    p.set_defaults(fn=cmd_inject)
    p = sub.add_parser("listen", help="print live output spikes as `tick population id`")
    p.add_argument("--pop", help="only this population")
    p.add_argument("--seconds", type=float, default=0, help="stop after this long "
                                                            "(default: until Ctrl-C)")
    p.add_argument("--live", metavar="FILE", default=LIVE_FILE)
    p.set_defaults(fn=cmd_listen)
    sub.add_parser("ps", help="application cores: state, app id, name").set_defaults(fn=cmd_ps)
    p = sub.add_parser("iobuf", help="print a core's IOBUF")
    for c in ("x", "y", "p"):
        p.add_argument(c, type=int)
    p.set_defaults(fn=cmd_iobuf)
    p = sub.add_parser("routes", help="a chip's multicast routing table")
    p.add_argument("x", type=int)
    p.add_argument("y", type=int)
    p.set_defaults(fn=cmd_routes)
    sub.add_parser("counters", help="every router's diagnostic counters").set_defaults(
        fn=cmd_counters)
    p = sub.add_parser("stop", help="stop an application")
    p.add_argument("app_id", type=int, nargs="?", default=APP_ID)
    p.set_defaults(fn=cmd_stop)
    args = ap.parse_args(argv)
    try:
        return args.fn(args)
    except (ScpError, BoardStartError, OSError, NetworkFileError, NetworkError, CliError,
            TimeoutError, MemoryError) as e:
        print(f"spinn_host: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("spinn_host: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
