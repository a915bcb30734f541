"""Command-line helpers shared by our CLIs: one clear line on a usage error."""
import argparse
import sys


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a bad argument gets a single line on stderr and exit 2
    (``--help`` still prints the full usage)."""

    def error(self, message):
        print(f"{self.prog}: error: {message} (see --help)", file=sys.stderr)
        raise SystemExit(2)
