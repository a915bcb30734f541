"""McTable: the MC router table, its SARK copy and the entry allocator
(sark_hw.c rtr_mc_init / rtr_mc_clear / rtr_mc_set; sark_alloc.c rtr_alloc_id /
rtr_free / rtr_free_id / rtr_alloc_max; protocols §3.4.5, §3.4.6)."""
import numpy as np
import pytest

from spinn_emu.router.table import McTable

N = 1024


def assert_free_pattern(t, lo, hi):
    assert (t.key[lo:hi] == 0xFFFFFFFF).all()
    assert (t.mask[lo:hi] == 0).all()
    assert (t.copy["key"][lo:hi] == 0xFFFFFFFF).all()
    assert (t.copy["mask"][lo:hi] == 0).all()
    assert (t.copy["route"][lo:hi] == 0xFF000000).all()
    assert (t.route[lo:hi] & 0xFFFFFF == 0).all()       # 24-bit route RAM


def test_fresh_table_is_all_free():
    t = McTable()
    assert len(t.key) == len(t.mask) == len(t.route) == N
    assert len(t.copy) == N + 1
    assert t.copy.dtype.itemsize == 16                 # {next, free, route, key, mask}
    assert_free_pattern(t, 0, N)
    assert t.max_free() == 1023
    assert t.rtr_free == 1


def test_extra_copy_entry_is_marked_unused():
    assert McTable().copy["route"][N] == 0xFF000000


def test_set_keeps_app_id_in_the_copy_only():
    t = McTable()
    t.set(5, 0x12340000, 0xFFFF0000, 0x00ABCDEF, 42)
    assert (t.key[5], t.mask[5], t.route[5]) == (0x12340000, 0xFFFF0000, 0x00ABCDEF)
    assert (t.copy["key"][5], t.copy["mask"][5]) == (0x12340000, 0xFFFF0000)
    assert t.copy["route"][5] == 0x00ABCDEF                   # sark_hw.c rtr_mc_set
    assert t.copy["free"][5] == 0x8000 | 42
    t.set(6, 1, 1, 0x7F000001, 3)                     # only the 24-bit route reaches hardware
    assert t.route[6] == 1
    assert t.copy["route"][6] & 0xFFFFFF == 1


def test_clear_restores_the_free_pattern():
    t = McTable()
    for e in range(10, 20):
        t.set(e, e, 0xFFFFFFFF, 1 << 6, 1)
    t.clear(12, 5)
    assert_free_pattern(t, 12, 17)
    assert t.key[11] == 11 and t.key[17] == 17


def test_init_clears_and_resets_the_allocator():
    t = McTable()
    t.alloc(100, 1)
    t.set(3, 3, 3, 3, 1)
    t.init()
    assert_free_pattern(t, 0, N)
    assert t.max_free() == 1023
    assert t.alloc(1023, 2) == 1


def test_alloc_first_fit_and_limits():
    t = McTable()
    assert t.alloc(0, 1) == 0
    assert t.alloc(1024, 1) == 0
    assert t.alloc(10, 1) == 1
    assert t.alloc(5, 1) == 11
    assert t.alloc(1, 2) == 16
    assert t.max_free() == 1023 - 16
    t.free(11, 0)
    assert t.max_free() == 1023 - 16               # the hole (5) is smaller than the tail
    assert t.alloc(3, 3) == 11                     # first fit: the hole
    assert t.alloc(2, 3) == 14                     # exactly the rest of the hole
    assert t.alloc(1, 3) == 17


def test_alloc_everything_then_nothing():
    t = McTable()
    assert t.alloc(1023, 1) == 1
    assert t.max_free() == 0
    assert t.alloc(1, 1) == 0
    t.free(1, 0)
    assert t.max_free() == 1023


def test_free_merges_neighbours():
    t = McTable()
    a, b, c = t.alloc(10, 1), t.alloc(10, 1), t.alloc(10, 1)
    t.free(a, 0)
    t.free(c, 0)
    assert t.max_free() == 1023 - 20
    t.free(b, 0)
    assert t.max_free() == 1023
    assert t.alloc(1023, 1) == 1


def test_free_with_clear_clears_only_the_block():
    t = McTable()
    a, b = t.alloc(4, 1), t.alloc(4, 1)
    for e in range(a, b + 4):
        t.set(e, 0x100 + e, 0xFFFFFFFF, 1, 1)
    t.free(a, 1)
    assert_free_pattern(t, a, a + 4)
    assert list(t.key[b:b + 4]) == [0x100 + e for e in range(b, b + 4)]
    t.free(b, 0)                                   # no clear: entries stay
    assert list(t.key[b:b + 4]) == [0x100 + e for e in range(b, b + 4)]


def test_free_outside_the_allocator_range_is_ignored():
    t = McTable()
    t.alloc(10, 1)
    before = t.copy.copy()
    t.free(0, 1)
    t.free(1024, 1)
    assert np.array_equal(t.copy, before)


def test_free_id_counts_blocks_of_one_app():
    t = McTable()
    apps = [7, 8, 7, 7]
    blocks = [t.alloc(3, a) for a in apps]
    for b, a in zip(blocks, apps):
        for e in range(b, b + 3):
            t.set(e, e, 0xFFFFFFFF, 1, a)          # rtr_mc_set rewrites free with the app
    assert t.free_id(7, 1) == 3
    assert t.free_id(7, 1) == 0
    assert_free_pattern(t, blocks[0], blocks[0] + 3)
    assert t.key[blocks[1]] == blocks[1]           # app 8's block untouched
    assert t.is_allocated(blocks[1])
    assert not t.is_allocated(blocks[0])
    assert t.free_id(8, 0) == 1
    assert t.max_free() == 1023


# --- a host may overwrite the copy (it lies in the system heap): walks stay bounded ---

def test_walks_end_at_a_self_linked_free_entry(caplog):
    """Issue 12 defect 2: the half-word written at rtr_copy + 18 (entry 1's free link
    = 1) sent rtr_alloc_max round for ever; every walk now ends with an error logged."""
    t = McTable()
    t.copy["free"][1] = 1
    assert t.max_free() == 1023                    # the block at 1 is still seen
    assert t.alloc(2000, 3) == 0                   # too big: walks the whole list, ends
    assert t.alloc(4, 3) == 1
    t.free(1, 1)
    assert t.free_id(3, 1) == 0
    assert "rtr_copy[1].free = 1 is not a later entry" in caplog.text


@pytest.mark.parametrize("field, value", [("next", 1), ("next", 0xFFFF), ("free", 0xFFFF),
                                          ("next", 0)])
def test_walks_end_at_any_overwritten_link(field, value):
    t = McTable()
    a = t.alloc(5, 2)
    t.alloc(7, 3)
    t.free(a, 1)
    for e in (1, a, a + 5, 1024):
        if e < len(t.copy):
            t.copy[field][e] = value
    t.max_free()
    t.alloc(3, 4)
    t.free_id(3, 1)
    t.free(a, 1)


def test_double_free_does_not_link_an_entry_to_itself():
    t = McTable()
    a = t.alloc(5, 2)
    t.alloc(5, 2)
    t.free(a, 1)
    t.free(a, 1)
    assert int(t.copy["free"][a]) != a
    assert t.max_free() == 1024 - 11                # [1, 6) free, [6, 11) app 2, [11, 1024) free
