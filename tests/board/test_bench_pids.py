"""make bench's view of a board's processes (its memory figure sums them)."""
def test_a_board_s_processes_are_each_counted_once():
    """The bench's memory figure: the supervisor and its forked worker share a command
    line, and the worker is also the supervisor's child; it must be summed once."""
    from tests.conftest import Board, new_host
    from spinn_emu.bench import _board_pids
    b = Board(new_host())
    try:
        pids = _board_pids(b.host)
        assert len(pids) == len(set(pids)) == 1 + len(b.workers())
    finally:
        assert b.stop() == 0
        b.cleanup()
