"""Every APLX in the sPyNNaker / FEC 1!7.4.1 wheels is identified by its build name
(docs/spynnaker.md): the emulated ones select their kernel, the rest are refused with
their name; a shorter image over a longer one's stale tail is still itself."""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from spinn_emu.core.aplx import EMULATED_BINARIES, ImageError, identify_image
from spinn_emu.protocol.aplx import find_build_name, looks_like_aplx

from .test_spynnaker import spynnaker_python

pytestmark = [pytest.mark.interop]


def wheel_binaries():
    py = spynnaker_python()
    out = subprocess.run(
        [py, "-c", "import spynnaker, spinn_front_end_common as f, os;"
                   "print(os.path.dirname(spynnaker.__file__));"
                   "print(os.path.dirname(f.__file__))"],
        capture_output=True, text=True, check=True).stdout.split()
    return sorted(p for d in out for p in Path(d).rglob("*.aplx"))


def test_every_binary_of_the_wheels_is_named_and_emulated_or_refused():
    files = wheel_binaries()
    assert len(files) >= 100
    for f in files:
        raw = f.read_bytes()
        name = f.stem
        assert looks_like_aplx(raw), f
        assert find_build_name(raw) == name[:15], f
        if name in EMULATED_BINARIES:
            assert identify_image(raw).kernel == EMULATED_BINARIES[name]
        else:
            with pytest.raises(ImageError, match=name[:15]):
                identify_image(raw)
    assert {f.stem for f in files} >= set(EMULATED_BINARIES)


def test_a_shorter_binary_over_a_longer_ones_tail_is_itself():
    files = {f.stem: f.read_bytes() for f in wheel_binaries()}
    big = files["synapse_expander"]
    for name, raw in files.items():
        if len(raw) < len(big):
            mixed = raw + big[len(raw):]
            assert find_build_name(mixed, known=EMULATED_BINARIES) in (name, name[:15])
