"""The live injector's compiled queue (FEC reverse_iptag_multicast_source in live mode):
events due now go out in one tick, those without a payload first, each kind in arrival
order; dated events wait for their tick or, if already past, are dropped as late; a
full queue counts what it cannot take."""
from types import SimpleNamespace

import numpy as np

from spinn_emu.core.kernels import injector as li
from spinn_emu.core.kernels.injector import SpikeInjector
from spinn_emu.core.tick_kernel import PacketSink
from spinn_emu.protocol.eieio import EieioData, EieioType


def injector():
    k = SpikeInjector.__new__(SpikeInjector)
    k.cfg = SimpleNamespace(has_key=1, apply_prefix=0, prefix=0, prefix_type=0, check_keys=0,
                            key_space=0, mask=0)
    k.queue = np.zeros((li.MAX_PENDING, 3), np.int64)
    k.qsc = np.zeros(li.N_QSC, np.int64)
    k.received = k.sent = k.late = k.bad = 0
    k.send_buffer_loaded, k.sched_due = True, ()
    return k


def _queue(k, events):
    """(due or None, key, payload or None), in arrival order."""
    for due, key, pl in events:
        if pl is None:
            pkt = EieioData(EieioType.KEY_32_BIT, (key,), payload_prefix=due,
                            timestamp=due is not None)
        else:
            pkt = EieioData(EieioType.KEY_PAYLOAD_32_BIT, (key,), (pl,))
        k._accept(pkt)


def _tick(k, t):
    out = PacketSink()
    k.tick(t, out)
    keys, pls, flags = out.arrays()
    return list(zip(keys.tolist(), pls.tolist(), flags.tolist()))


def test_due_events_plain_first_then_with_payloads_in_arrival_order():
    k = injector()
    _queue(k, [(None, 1, None), (None, 2, 20), (5, 3, None), (None, 4, None),
               (None, 5, 50), (4, 6, None)])
    assert _tick(k, 4) == [(1, 0, 0), (4, 0, 0), (6, 0, 0), (2, 20, 1), (5, 50, 1)]
    assert k.qsc[li.Q_N] == 1                    # the one due at 5 waits
    assert _tick(k, 5) == [(3, 0, 0)]
    assert k.qsc[li.Q_SENT] == 6 and k.qsc[li.Q_LATE] == 0


def test_events_for_a_past_tick_are_late():
    k = injector()
    _queue(k, [(2, 7, None), (9, 8, None)])
    assert _tick(k, 3) == []
    assert k.qsc[li.Q_LATE] == 1 and k.qsc[li.Q_N] == 1


def test_a_full_queue_counts_the_overflow():
    k = injector()
    k.qsc[li.Q_N] = li.MAX_PENDING - 1
    _queue(k, [(None, 1, None), (None, 2, None), (None, 3, None)])
    assert k.qsc[li.Q_N] == li.MAX_PENDING and k.qsc[li.Q_OVERFLOW] == 2
    assert k.queue[li.MAX_PENDING - 1, 1] == 1
