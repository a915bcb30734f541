"""make bench's attribution of real-time overruns to the stall probe's gaps."""
from spinn_emu.bench import attribute_overruns


def test_an_overrun_inside_a_stall_or_its_catch_up_is_explained():
    gaps = [(10.0, 0.004)]                     # a 4 ms stall from t = 10 s
    runs = [(10.002, 3),                       # during it
            (10.050, 1),                       # 46 ticks after it ended: catching up
            (10.100, 2),                       # 96 ticks after: not explained
            (5.0, 1)]                          # long before: not explained
    assert attribute_overruns(runs, gaps) == (4, 3)


def test_overlapping_gaps_merge_and_no_gaps_explain_nothing():
    gaps = [(1.0, 0.002), (1.001, 0.1)]
    assert attribute_overruns([(1.15, 1)], gaps) == (1, 0)
    assert attribute_overruns([(1.0, 5)], []) == (0, 5)

