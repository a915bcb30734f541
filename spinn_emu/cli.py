"""``spinn_emu``: run an emulated board, write application images, check kernels."""
import argparse

from spinn_emu.cliutil import OneLineParser
import ipaddress
import os
import sys

from spinn_emu import consts as C


def _fail(msg):
    print(f"spinn_emu: error: {msg}", file=sys.stderr)
    return 2


def _host(value):
    try:
        ipaddress.IPv4Address(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--host must be an IPv4 address, not {value!r}") from None
    return value


def cmd_boot(args):
    from spinn_emu.machine import Machine, MachineError
    try:
        machine = Machine.named(args.board)
    except MachineError as e:
        return _fail(str(e))
    if args.workers is not None and not 1 <= args.workers <= machine.n_chips:
        return _fail(f"--workers must be 1..{machine.n_chips} for {machine.name}, "
                     f"not {args.workers}")
    if args.threads is not None and not 1 <= args.threads <= (os.cpu_count() or 1):
        return _fail(f"--threads must be 1..{os.cpu_count() or 1} (this machine's CPU cores), "
                     f"not {args.threads}")
    if args.pcap:
        try:
            open(args.pcap, "wb").close()
        except OSError as e:
            return _fail(f"cannot write --pcap {args.pcap}: {e.strerror}")
    from spinn_emu.supervisor import run_board
    return run_board(args.host, args.booted, args.pcap, args.seed, machine, args.workers,
                     args.threads)


def cmd_image(args):
    from spinn_emu.core.aplx import ImageError, build_image
    try:
        img = build_image(args.kernel)
    except ImageError as e:
        return _fail(str(e))
    try:
        with open(args.output, "wb") as f:
            f.write(img)
    except OSError as e:
        return _fail(f"cannot write {args.output}: {e.strerror}")
    print(f"spinn_emu: wrote {len(img)}-byte image for kernel {args.kernel!r} to {args.output}")
    return 0


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] == "golden-check":
        from spinn_emu.golden import main as golden_main
        return golden_main(argv[1:])
    ap = OneLineParser(prog="spinn_emu", description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("boot", help="run an emulated board in the foreground")
    b.add_argument("--board", default="spinn3",
                   help="board: spinn3 (default) or mesh:WxH, a synthetic W x H mesh "
                        "without wrap-around (e.g. mesh:3x1, a line of three chips)")
    b.add_argument("--workers", type=int, metavar="N",
                   help="worker processes hosting the chips (default: one per two CPU "
                        "cores, 1..4; 4 keeps one chip per process)")
    b.add_argument("--threads", type=int, metavar="N",
                   help="threads per worker sharing its cores' work in each tick (default: "
                        "the CPU cores divided among the workers, at least 1)")
    b.add_argument("--host", type=_host, default=C.DEFAULT_HOST,
                   help=f"IPv4 address to bind (default {C.DEFAULT_HOST}; loopback only "
                        "unless told otherwise)")
    b.add_argument("--booted", action="store_true", help="start ready, without a boot image")
    b.add_argument("--pcap", metavar="FILE", help="write every UDP datagram to a pcap file")
    b.add_argument("--seed", type=int, default=0, help="seed for the board's random sources")
    b.set_defaults(fn=cmd_boot)
    i = sub.add_parser("image", help="write an application image selecting a built-in kernel")
    i.add_argument("kernel", help="kernel name, e.g. idle")
    i.add_argument("-o", "--output", required=True, metavar="FILE")
    i.set_defaults(fn=cmd_image)
    sub.add_parser("golden-check", help="run the golden kernel traces in DIR... (see its --help)")
    args = ap.parse_args(argv)
    return args.fn(args)


if __name__ == "__main__":
    raise SystemExit(main())
