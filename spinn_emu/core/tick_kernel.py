"""The interface between the tick engine and a computing kernel.

A *tick kernel* runs in lockstep with every other core of the board (see
``spinn_emu/tick_engine.py``). Per tick T the engine calls, on every chip:

1. ``kernel.tick(T, out)`` for each running core in core order: the timer
   callback (ring buffers into neurons, neuron update, Poisson draws,
   injected events, ...). Packets the core sends go to ``out.send(keys,
   payloads=None)``.
2. routes every packet of the tick across the board, over as many hops as
   its route takes;
3. ``kernel.receive(T, keys, payloads, has_payload)`` for each core that
   packets reached this tick (the order is deterministic): spike processing,
   i.e. master population table, synaptic rows, ring buffers;
4. ``kernel.end_tick(T)`` (recording commit, live output).

Kernels keep their state in numpy arrays and do their per-tick work in numba.
Configuration comes from the core's SDRAM regions (``initialise``); a bad
region raises :class:`spinn_emu.core.app_core.KernelError` and the core goes
to RTE with the reason in its IOBUF.
"""
import numpy as np


class PacketSink:
    """Collects the multicast packets sent by local cores during one tick."""

    def __init__(self):
        self.keys = []
        self.payloads = []
        self.flags = []

    def send(self, keys, payloads=None):
        keys = np.asarray(keys, dtype=np.uint32)
        if keys.size == 0:
            return
        self.keys.append(keys)
        if payloads is None:
            self.payloads.append(np.zeros(keys.size, np.uint32))
            self.flags.append(np.zeros(keys.size, np.uint8))
        else:
            self.payloads.append(np.asarray(payloads, dtype=np.uint32))
            self.flags.append(np.ones(keys.size, np.uint8))

    def arrays(self):
        if not self.keys:
            return (np.zeros(0, np.uint32), np.zeros(0, np.uint32), np.zeros(0, np.uint8))
        return (np.concatenate(self.keys), np.concatenate(self.payloads),
                np.concatenate(self.flags))


class TickKernel:
    """Base class: a kernel the tick engine drives. See the module docstring."""
    name = "?"
    lockstep = True

    def __init__(self, core):
        self.core = core
        self.run_ticks = None          # None: run until stopped
        self.timer_period_us = 1000
        self.time_scale_factor = 1
        self.fast = False

    def initialise(self):
        pass

    def tick(self, t, out):
        pass

    def receive(self, t, keys, payloads, has_payload):
        pass

    def end_tick(self, t):
        pass

    def pause(self, t):
        """The run reached its end after tick ``t`` (flush recordings)."""

    def on_signal(self, sig):
        pass

    def on_sdp(self, msg):
        pass

    def stop(self):
        pass
