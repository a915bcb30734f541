"""numba's cache is one directory per state of the emulator's sources
(spinn_emu/numba_cache.py): a caller cached in one file must never run the old code of
a kernel changed in another."""
import os
import shutil
import subprocess
import sys

from spinn_emu import numba_cache

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_the_hash_is_the_makefiles():
    shell = subprocess.run("cat $(find spinn_emu -name '*.py' | LC_ALL=C sort) | sha1sum",
                           shell=True, cwd=ROOT, capture_output=True, text=True, check=True)
    assert numba_cache.source_hash() == shell.stdout[:12]


def test_a_changed_source_gets_another_directory(tmp_path):
    pkg = tmp_path / "spinn_emu"
    shutil.copytree(os.path.join(ROOT, "spinn_emu"), pkg,
                    ignore=shutil.ignore_patterns("__pycache__"))
    (tmp_path / "pyproject.toml").write_text("")
    before = numba_cache.cache_dir(str(pkg))
    assert before == str(tmp_path / ".numba_cache" / numba_cache.source_hash(str(pkg)))
    with open(pkg / "core" / "kernels" / "lif.py", "a") as f:
        f.write("\n# changed\n")
    assert numba_cache.cache_dir(str(pkg)) != before
    os.remove(tmp_path / "pyproject.toml")              # not a checkout: the user's cache
    assert "spinn_emu" in numba_cache.cache_dir(str(pkg)).split(os.sep)


def _cache_dir_seen(env):
    code = ("import spinn_emu.core.kernels.lif, numba.core.config as c; "
            "print(c.CACHE_DIR)")
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env,
                          capture_output=True, text=True, check=True).stdout.strip()


def test_numba_is_given_the_directory_unless_told_otherwise(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    assert _cache_dir_seen(env) == numba_cache.cache_dir()
    env["NUMBA_CACHE_DIR"] = str(tmp_path)
    assert _cache_dir_seen(env) == str(tmp_path)


def test_numba_imported_first_is_told_too():
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    code = ("import numba, numba.core.config as c; import spinn_emu.router.mc; "
            "print(c.CACHE_DIR)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env,
                         capture_output=True, text=True, check=True).stdout.strip()
    assert out == numba_cache.cache_dir()
