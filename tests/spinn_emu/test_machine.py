"""The machine as data (spinn_emu/machine.py): SpiNN-3, synthetic meshes, errors."""
import pytest

from spinn_emu.machine import Machine, MachineError


def test_spinn3():
    m = Machine.spinn3()
    assert m.chips == ((0, 0), (0, 1), (1, 0), (1, 1)) and m.eth_chip == (0, 0)
    assert (m.width, m.height, m.n_chips, m.cores_per_chip) == (2, 2, 4, 18)
    # chip-and-kernels §1.3: (0,0) has two links to (0,1) (N and S, wrapping)
    assert m.neighbour((0, 0), 2) == m.neighbour((0, 0), 5) == (0, 1)
    assert m.neighbour((0, 0), 3) is None                  # no W link on a SpiNN-3
    nb = m.neighbour_table()
    assert nb[0] == [2, 3, 1, -1, -1, 1]
    for c in m.chips:                                      # every link has its far end
        for l in m.links[c]:
            assert m.neighbour(m.neighbour(c, l), (l + 3) % 6) == c


def test_mesh_has_no_wrap_around():
    m = Machine.mesh(3, 2)
    assert m.n_chips == 6
    assert m.links[(0, 0)] == (0, 1, 2)                    # E, NE, N
    assert m.links[(2, 1)] == (3, 4, 5)                    # W, SW, S
    assert m.neighbour((2, 0), 0) is None
    assert m.index((1, 1)) == 3


@pytest.mark.parametrize("text, ok", [("spinn3", True), ("mesh:3x1", True), ("mesh:1x1", True),
                                      ("spinn5", False), ("mesh:3", False), ("mesh:0x2", False),
                                      ("mesh:axb", False), ("mesh:100x100", False)])
def test_named(text, ok):
    if ok:
        assert Machine.named(text).name == text
    else:
        with pytest.raises(MachineError):
            Machine.named(text)


def test_a_link_without_a_far_end_is_refused():
    with pytest.raises(MachineError, match="no far end"):
        Machine("bad", 2, 1, ((0, 0), (1, 0)), {(0, 0): (0,), (1, 0): ()}, wrap=False)
