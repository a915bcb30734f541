"""Where numba keeps the emulator's compiled kernels: one directory per state of the
sources.

numba's on-disk cache checks only the file of a cached function, not those of the
functions it calls: a batch call cached in ``core/batch.py`` keeps the machine code of
a kernel in ``core/kernels/`` that has changed since (docs/performance.md §11). So,
unless ``NUMBA_CACHE_DIR`` is set, the cache goes to a directory named by a hash of
every ``spinn_emu/**/*.py`` -- the Makefile's ``SRC_HASH``, the same directory when
run from a source checkout (``<checkout>/.numba_cache/<hash>``), else
``~/.cache/spinn_emu/numba/<hash>``. :func:`use_source_cache` runs when
:mod:`spinn_emu.core` or :mod:`spinn_emu.router` (the packages with numba code) is
first imported.
"""
import hashlib
import os
import sys

_PACKAGE = os.path.dirname(os.path.abspath(__file__))


def source_hash(package=_PACKAGE):
    """The first 12 hex digits of the SHA-1 of every ``*.py`` under ``package``,
    concatenated in the byte order of their paths relative to its parent (as
    ``cat $(find spinn_emu -name '*.py' | LC_ALL=C sort) | sha1sum`` from there)."""
    root = os.path.dirname(package)
    paths = []
    for d, dirs, files in os.walk(package):
        dirs[:] = [x for x in dirs if x != "__pycache__"]
        paths += [os.path.relpath(os.path.join(d, f), root) for f in files if f.endswith(".py")]
    h = hashlib.sha1()
    for p in sorted(paths, key=lambda s: s.encode()):
        with open(os.path.join(root, p), "rb") as f:
            h.update(f.read())
    return h.hexdigest()[:12]


def cache_dir(package=_PACKAGE):
    """The directory :func:`use_source_cache` gives numba."""
    root = os.path.dirname(package)
    if os.path.exists(os.path.join(root, "pyproject.toml")):      # a source checkout
        base = os.path.join(root, ".numba_cache")
    else:
        base = os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"),
                            "spinn_emu", "numba")
    return os.path.join(base, source_hash(package))


def use_source_cache():
    """Point numba's cache at :func:`cache_dir` unless ``NUMBA_CACHE_DIR`` says
    otherwise. Returns the directory in use (None: numba's own default)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    try:
        path = cache_dir()
    except OSError:
        return None                       # sources unreadable: numba's default then
    os.environ["NUMBA_CACHE_DIR"] = path  # (numba reads it at import; board processes inherit it)
    config = sys.modules.get("numba.core.config")
    if config is not None:                # numba already imported: its config too
        config.CACHE_DIR = path
    return path
