"""``lsm``: the thesis Liquid State Machine on the board, through host_tools.

* ``deploy`` -- map and load the closed-loop LSM (10 live inputs, N reservoir, 2
  readouts, live output), start it and print its live endpoints (JSON in --live);
* ``run`` -- the LSM in closed loop with the simulated arm for --seconds under a
  controller (the spiking readouts, the demonstration, or the zero command);
  writes the traces (.npz) and a plot;
* ``learn`` -- the learning experiment: demonstration, readout training, tracking
  against the zero command, hold and release (replay vs LSM); prints the figures;
* ``stability`` -- the thesis' Fig. 6.13 settings and N = 2000 with and without
  1/sqrt(N) scaling: spectra, activity after a 40 ms stimulus, a verdict each.

``--realtime`` paces the board at 1 ms per tick (the default is lockstep: the host
advances the board one 20 ms cycle at a time). Without ``--board`` a private
emulator is started and stopped afterwards.
"""
import math
import sys

import numpy as np

from spinn_emu.cliutil import OneLineParser


def _say(text):
    print(f"lsm: {text}", file=sys.stderr, flush=True)


def cmd_stability(args):
    from host_tools import plotting
    from host_tools.board import board
    from host_tools.boot import boot
    from host_tools.machine import discover_machine
    from host_tools.transport import ScpConnection
    from lsm_app import stability as S
    settings = [(200, lab, me, mi) for lab, me, mi in S.FIG_6_13]
    s = math.sqrt(200.0 / 2000.0)
    settings += [(2000, "N 2000, 1/sqrt(N) scaled", 0.2 * s, 0.8 * s),
                 (2000, "N 2000, unscaled", 0.2, 0.8)]
    rows = []
    with board(args.board, _say) as host:
        boot(host, progress=_say)
        with ScpConnection(host) as conn:
            machine = discover_machine(conn)
            for k, (n, label, mu_e, mu_i) in enumerate(settings):
                _say(f"{label} (N = {n}, mean E {mu_e:.3f} nA, I {mu_i:.3f} nA)")
                rows.append(S.run_setting(conn, machine, n, label, mu_e, mu_i, 110 + k,
                                          args.ms))
    print("| setting | N | mean E / I (nA) | spikes | last spike (ms) | verdict | radius "
          "measured / sparse / Rajan-Abbott |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        last = "-" if r["last"] is None else f"{r['last']:.0f}"
        print(f"| {r['label']} | {r['n']} | {r['mu_e']:.3f} / {r['mu_i']:.3f} | {r['spikes']} | "
              f"{last} | {'stable' if r['stable'] else 'unstable'} | {r['measured']:.2f} / "
              f"{r['radius']:.2f} / {r['rajan_abbott']:.2f} |")
    if args.plot:
        fig = plotting.stability(rows, title="Reservoir stability: spectra of J and the "
                                 "activity after a 40 ms stimulus")
        plotting.save(fig, args.plot)
        print(f"plots written to {args.plot}")
    return 0


APP_ID = 60


def _knobs(args):
    return dict(mu_e=args.mu_e, mu_i=args.mu_i, input_scaling=not args.no_input_scaling,
                balanced=args.balanced)


def _deployed(args, host, conn):
    from lsm_app import loop
    net = loop.thesis_lsm(args.n, args.model, seed=args.seed, **_knobs(args))
    return loop.LsmBoard(conn, host, net, APP_ID, realtime=args.realtime, progress=_say)


class _Session:
    """Boot (or find) the board, deploy the LSM; stop it afterwards."""

    def __init__(self, args):
        self.args = args

    def __enter__(self):
        from host_tools.board import board
        from host_tools.boot import boot
        from host_tools.transport import ScpConnection
        self._board = board(self.args.board, _say)
        host = self._board.__enter__()
        try:
            boot(host, progress=_say)
            self.conn = ScpConnection(host)
            self.lsm = _deployed(self.args, host, self.conn)
        except BaseException:
            self._board.__exit__(None, None, None)
            raise
        return self.lsm

    def __exit__(self, *exc):
        try:
            self.lsm.close()
            self.lsm.stop()
            self.conn.close()
        finally:
            self._board.__exit__(*exc)


def cmd_deploy(args):
    from spinn_emu.consts import Signal
    from host_tools import controller as ctl
    from host_tools.board import board
    from host_tools.boot import boot
    from host_tools.live import LiveEndpoints
    from host_tools.transport import ScpConnection
    from host_tools import application as app
    from host_tools.machine import discover_machine
    from host_tools.mapping import map_network
    from spinn_emu.protocol import regions as L
    from lsm_app import loop
    net = loop.thesis_lsm(args.n, args.model, seed=args.seed, **_knobs(args))
    with board(args.board, _say) as host:
        boot(host, progress=_say)
        with ScpConnection(host) as conn:
            m = map_network(net, discover_machine(conn), run_ticks=0,
                            pacing=L.PACING_REAL_TIME if args.realtime else L.PACING_FAST)
            n = app.load(conn, m, APP_ID, _say)
            ep = LiveEndpoints.of(m)
            ep.set_reverse_tags(conn)
            ep.save(args.live)
            for label, (port, _tag, size, (x, y, p)) in ep.injectors.items():
                print(f"live input {label}: {size} ids, raw EIEIO to {host}:{port} "
                      f"(core {x},{y},{p})")
            print(f"live output: {', '.join(sorted({o[0] for o in ep.outputs}))} through IP "
                  f"tag {ep.live_tag} (spinn_host --board {host} listen --live {args.live})")
            ctl.send_signal(conn, Signal.SIG_SYNC0, APP_ID)
            print(f"started the LSM (N = {args.n}, {args.model}, "
                  f"{'real time' if args.realtime else 'fast'}) as app {APP_ID} on {host}: "
                  f"{n} cores; endpoints in {args.live}")
            if not args.board:
                print("(a private board: stopped now; give --board HOST to keep it running)")
                ctl.stop_application(conn, APP_ID)
    return 0


def cmd_run(args):
    import os
    from lsm_app import learning as LR
    from lsm_app import loop
    from lsm_app.arm import Arm
    cycles = int(round(args.seconds * 1000 / loop.CYCLE_MS))
    with _Session(args) as lsm:
        arm = Arm()
        enc = loop.Encoder(arm, kind=args.encoding, rng=np.random.default_rng(args.seed))
        per = int(round(args.period * 1000 / loop.CYCLE_MS))
        cmds = LR.demonstration_commands(arm, per, period_s=args.period)
        target = (LR.demonstration_target(arm, args.period)
                  if args.encoding == "tuning+target" else None)
        ctl = {"spiking": loop.spiking_readout_controller(arm),
               "zero": loop.zero_controller(arm),
               "demo": loop.replay_controller(cmds, 0)}[args.controller]
        _say(f"{args.seconds:g} s in closed loop, controller {args.controller}, "
             f"{'real time' if args.realtime else 'lockstep'}")
        log = loop.run_loop(lsm, arm, ctl, cycles, enc, target=target, progress=_say,
                            first_command=cmds[0] if args.controller == "demo" else None,
                            keep_spikes=True)
        labels = list(lsm.live.labels)
    th = np.degrees(np.asarray(log.theta_ms))
    print(f"ran {args.seconds:g} s in {log.wall_s:.1f} s of wall clock; reservoir "
          f"{np.mean(log.n_spikes) / lsm.n_reservoir / 0.02:.1f} Hz; joint angle "
          f"{th.min():+.1f} .. {th.max():+.1f} deg")
    if log.latency_ms:
        print(f"real time: window end -> command p50 {np.percentile(log.latency_ms, 50):.2f} ms,"
              f" p99 {np.percentile(log.latency_ms, 99):.2f} ms; late windows "
              f"{log.late_windows}")
    os.makedirs(args.out, exist_ok=True)
    npz = os.path.join(args.out, "lsm_run.npz")
    np.savez_compressed(npz, labels=np.array(labels), **log.arrays())
    from host_tools import plotting
    fig, ax = plotting.plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    t = np.arange(len(th)) / 1000
    ax[0].plot(t, th)
    ax[0].set_ylabel("joint angle (deg)")
    tc = np.arange(len(log.states)) * loop.CYCLE_MS / 1000
    ax[1].imshow(np.asarray(log.states).T[::10], aspect="auto", origin="lower",
                 extent=(0, tc[-1] + 0.02 if len(tc) else 1, 0, lsm.n_reservoir),
                 cmap="viridis")
    ax[1].set_ylabel("reservoir neuron (every 10th)")
    ax[2].plot(tc, np.asarray(log.readout))
    ax[2].set_ylabel("readout rate (Hz, alpha)")
    ax[2].set_xlabel("time (s)")
    fig.suptitle(f"LSM closed loop, controller {args.controller} "
                 f"({'real time' if args.realtime else 'lockstep'})")
    png = os.path.join(args.out, "lsm_run.png")
    plotting.save(fig, png)
    print(f"traces in {npz}, plot in {png}")
    return 0


def cmd_learn(args):
    from lsm_app import experiment as E
    with _Session(args) as lsm:
        res = E.run(lsm, period_s=args.period, encoding=args.encoding, seed=args.seed,
                    progress=_say)
    for line in E.summary_lines(res):
        print(line)
    if args.plot:
        E.plot(res, args.plot)
        print(f"plots written to {args.plot}")
    return 0


def _lsm_args(p, realtime=True):
    import argparse
    from lsm_app import loop
    p.add_argument("--board", metavar="HOST", default=argparse.SUPPRESS,
                   help="a booted or unbooted board (default: a private emulator)")
    p.add_argument("--n", type=_positive, default=2000, help="reservoir size (default 2000)")
    p.add_argument("--model", choices=("lif", "izk"), default="lif")
    p.add_argument("--mu-e", type=float, metavar="NA",
                   help="mean excitatory weight (default 2.828 / sqrt(N) nA)")
    p.add_argument("--mu-i", type=float, metavar="NA",
                   help="mean inhibitory weight magnitude (default 4 x the excitatory)")
    p.add_argument("--no-input-scaling", action="store_true",
                   help="input connectivity 0.3, not 0.3 sqrt(200 / N)")
    p.add_argument("--balanced", action="store_true",
                   help="scale each neuron's inhibitory weights so its column of J sums to 0")
    p.add_argument("--seed", type=int, default=1)
    if realtime:
        p.add_argument("--realtime", action="store_true",
                       help="pace the board at 1 ms per tick (default: lockstep)")
    p.add_argument("--encoding", choices=loop.KINDS, default=loop.KINDS[0])
    p.add_argument("--period", type=float, default=4.0,
                   help="the demonstrated sinusoid's period in s (default 4)")


def _positive(text):
    import argparse
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if v < 10:
        raise argparse.ArgumentTypeError(f"{v}: at least 10 neurons")
    return v


def main(argv=None):
    import argparse
    ap = OneLineParser(prog="lsm", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--board", metavar="HOST", help="a booted or unbooted board")
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("stability", help="the stability analysis of lsm.md §2")
    p.add_argument("--ms", type=int, default=300, help="ticks per run (default 300)")
    p.add_argument("--plot", metavar="FILE.png", help="write the spectra and activity here")
    p.set_defaults(fn=cmd_stability)
    p = sub.add_parser("deploy", help="map, load and start the LSM; print its live endpoints")
    _lsm_args(p)
    p.add_argument("--live", metavar="FILE", default="lsm_live.json",
                   help="where to write the live endpoints (default lsm_live.json)")
    p.set_defaults(fn=cmd_deploy)
    p = sub.add_parser("run", help="the LSM in closed loop with the arm for a time")
    _lsm_args(p)
    p.add_argument("--seconds", type=float, default=5.0)
    p.add_argument("--controller", choices=("spiking", "demo", "zero"), default="spiking",
                   help="spiking: the two spiking readouts (untrained); demo: the "
                        "demonstration's commands; zero: motors at mid winding")
    p.add_argument("--out", metavar="DIR", default="out")
    p.set_defaults(fn=cmd_run)
    p = sub.add_parser("learn", help="learning from demonstration and hold-and-release")
    _lsm_args(p)
    p.add_argument("--plot", metavar="FILE.png", help="write the trajectories here")
    p.set_defaults(fn=cmd_learn)
    args = ap.parse_args(argv)
    from host_tools.board import BoardStartError
    from host_tools.transport import ScpError
    try:
        return args.fn(args)
    except (ScpError, BoardStartError, OSError, TimeoutError, ValueError) as e:
        print(f"lsm: error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
