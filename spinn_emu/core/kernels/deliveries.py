"""A tick's multicast deliveries as the compiled cores take them.

The router hands a chip's deliveries over as rows (:func:`spinn_emu.router.mc.
mc_route_chips`: ``(order, key, payload, cores | has_payload << FLAG_SHIFT)``) and the
chip's routing order as row indices (:func:`spinn_emu.router.mc.mc_chip_order`). A core
``p`` takes the rows, in that order, whose core bit ``p`` is set: each kernel's receive
(``rows, order, p``) reads them where they are, so a tick's deliveries are never copied
out per core.
"""
import numpy as np

from spinn_emu.router.mc import FLAG_SHIFT


def as_rows(keys, payloads=None, has_payload=None):
    """One core's packets (``keys`` with their ``payloads`` where ``has_payload``) as
    ``(rows, order, p)`` for a kernel's receive: core 0 of a chip that got them, in the
    order given (a kernel run alone: a test, the engine's Python path)."""
    keys = np.asarray(keys, dtype=np.uint32)
    n = keys.shape[0]
    rows = np.zeros((n, 4), np.int64)
    rows[:, 1] = keys
    rows[:, 3] = 1
    if payloads is not None:
        rows[:, 2] = np.asarray(payloads, dtype=np.uint32)
    if has_payload is not None:
        rows[:, 3] |= (np.asarray(has_payload) != 0).astype(np.int64) << FLAG_SHIFT
    return rows, np.arange(n, dtype=np.int64), 0
