"""``spinn_host``: host tools for a SpiNN-3 board, over UDP only.

Without ``--board HOST`` each command starts a private emulated board and
stops it afterwards.
"""
import sys

from spinn_emu.cliutil import OneLineParser

from host_tools.board import BoardStartError, board
from host_tools.transport import ScpConnection, ScpError


def _progress(text):
    print(f"spinn_host: {text}", file=sys.stderr, flush=True)


def cmd_info(args):
    from host_tools.boot import boot
    from host_tools.machine import discover
    with board(args.board, _progress) as host:
        x, y, name, ver = boot(host, progress=_progress)
        with ScpConnection(host) as conn:
            chips = discover(conn)
        print(f"{name} {ver} on {host}, boot chip ({x},{y}), {len(chips)} chips")
        for (cx, cy), c in sorted(chips.items()):
            idle = sum(1 for s in c.core_states[1:] if s == 15)
            print(f"  ({cx},{cy}) cores {c.n_cores} ({idle} idle) links "
                  f"{','.join(map(str, c.links))} sdram {c.largest_sdram_block} "
                  f"router {c.largest_rtr_block}{' ethernet ' + c.ip if c.ethernet else ''}")
    return 0


def main(argv=None):
    ap = OneLineParser(prog="spinn_host", description=__doc__)
    ap.add_argument("--board", metavar="HOST", help="address of a booted or unbooted board")
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("info", help="boot the board if needed and describe it").set_defaults(fn=cmd_info)
    args = ap.parse_args(argv)
    try:
        return args.fn(args)
    except (ScpError, BoardStartError, OSError) as e:
        print(f"spinn_host: error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
