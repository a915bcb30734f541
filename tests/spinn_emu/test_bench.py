"""make bench's attribution of real-time overruns to the stall probe's gaps."""
from spinn_emu.bench import _overrun_runs, attribute_overruns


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



def test_overrun_runs_come_from_the_boards_debug_reports():
    lines = ["spinn_emu: worker 0: 5000 ticks in 5.00 s (1000 us/tick); ...; 4 overruns",
             "spinn_emu: worker 0: overrun runs (monotonic s:ticks) 12.5000:3 13.0010:1",
             "spinn_emu: worker 1: overrun runs (monotonic s:ticks) 14.2500:2"]
    assert _overrun_runs(lines) == [(12.5, 3), (13.001, 1), (14.25, 2)]
    assert _overrun_runs(lines[:1]) == []


def test_overrun_runs_after_the_measured_cores_ended_are_left_out():
    """A run's first tick (from the session's first) lets the bench count only the
    ticks of the cores whose provenance it reads: live I/O cores run on after them."""
    lines = ["spinn_emu: worker 0: overrun runs (monotonic s:ticks:first tick) "
             "12.5000:3:100 13.0010:4:998 13.0100:2:1000"]
    assert _overrun_runs(lines, before=1000) == [(12.5, 3), (13.001, 2)]
    assert _overrun_runs(lines) == [(12.5, 3), (13.001, 4), (13.01, 2)]
