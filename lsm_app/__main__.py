"""``lsm``: the thesis Liquid State Machine on the board (issue 9, being built).

Commands so far: ``stability`` (the thesis' Fig. 6.13 settings and N = 2000 with and
without 1/sqrt(N) scaling: spectra, activity after a 40 ms stimulus, a verdict each).
Without ``--board`` a private emulator is started and stopped afterwards.
"""
import math
import sys

import numpy as np

from spinn_emu.cliutil import OneLineParser


def _say(text):
    print(f"lsm: {text}", file=sys.stderr, flush=True)


def cmd_stability(args):
    from spinn_emu.protocol import regions as L
    from host_tools import application as app
    from host_tools import controller as ctl
    from host_tools import plotting
    from host_tools.board import board
    from host_tools.boot import boot
    from host_tools.machine import discover_machine
    from host_tools.mapping import map_network
    from host_tools.transport import ScpConnection
    from lsm_app import stability as S
    settings = [(200, lab, me, mi) for lab, me, mi in S.FIG_6_13]
    s = math.sqrt(200.0 / 2000.0)
    settings += [(2000, "N 2000, 1/sqrt(N) scaled", 0.2 * s, 0.8 * s),
                 (2000, "N 2000, unscaled", 0.2, 0.8)]
    rows = []
    ticks = args.ms
    with board(args.board, _say) as host:
        boot(host, progress=_say)
        with ScpConnection(host) as conn:
            machine = discover_machine(conn)
            for k, (n, label, mu_e, mu_i) in enumerate(settings):
                _say(f"{label} (N = {n}, mean E {mu_e:.3f} nA, I {mu_i:.3f} nA)")
                m = map_network(S.stability_network(n, mu_e, mu_i), machine, run_ticks=ticks,
                                pacing=L.PACING_FAST)
                cores = app.load(conn, m, 110 + k)
                app.run(conn, m, 110 + k, cores, ticks)
                sp = np.concatenate([app.spikes(conn, m, "exc"), app.spikes(conn, m, "inh")])
                ctl.stop_application(conn, 110 + k)
                stable, last = S.verdict(sp[:, 1] if len(sp) else [])
                j = S.weight_matrix(n, mu_e, mu_i)
                ev = np.linalg.eigvals(j)
                rows.append(dict(label=f"{label}", n=n, mu_e=mu_e, mu_i=mu_i, eigenvalues=ev,
                                 radius=S.sparse_radius(n, mu_e, mu_i),
                                 measured=float(np.abs(ev).max()),
                                 rajan_abbott=S.rajan_abbott_radius(n, mu_e, mu_i),
                                 stimulus_ms=S.STIMULUS_MS, n_ticks=ticks,
                                 spike_times=sp[:, 1] if len(sp) else [], spikes=len(sp),
                                 last=last, stable=stable,
                                 verdict=("stable" if stable else "unstable")
                                 + (f", last spike {last:.0f} ms" if last is not None else "")))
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


def main(argv=None):
    ap = OneLineParser(prog="lsm", description=__doc__)
    ap.add_argument("--board", metavar="HOST", help="a booted or unbooted board")
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("stability", help="the stability analysis of lsm.md §2")
    p.add_argument("--ms", type=int, default=300, help="ticks per run (default 300)")
    p.add_argument("--plot", metavar="FILE.png", help="write the spectra and activity here")
    p.set_defaults(fn=cmd_stability)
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
