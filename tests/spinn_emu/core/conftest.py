"""Fixtures shared by the core tests (SC&MP handlers and application cores)."""
import pytest

from spinn_emu.chip import ChipConfig, lone_chip


@pytest.fixture
def chip(tmp_path):
    """A lone booted Chip(1,1): no board, no UDP."""
    c = lone_chip(ChipConfig(1, 1, str(tmp_path), booted=True))
    yield c
    c.close()
