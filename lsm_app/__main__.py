"""``lsm``: the thesis LSM application (not built yet: see the issues)."""
import sys

from spinn_emu.cliutil import OneLineParser


def main(argv=None):
    ap = OneLineParser(prog="lsm", description=__doc__)
    ap.parse_args(argv)
    print("lsm: the closed-loop LSM is not built yet; `make demo` shows what exists",
          file=sys.stderr)
    return 1


if __name__ == "__main__":
    raise SystemExit(main())
