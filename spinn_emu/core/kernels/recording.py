"""What the recording kernels (lif / izk neuron cores, poisson source) share.

:class:`RecordingKernel` is a :class:`~spinn_emu.core.tick_kernel.TickKernel` that

* stages the records of one tick (``_pending``) and commits them to its recording channels
  in :meth:`_commit`, at the end of every tick and before it pauses or stops;
* writes its provenance region (``provenance_region``, words in ``provenance_fields``
  order) when the run pauses and when it stops, and then logs a one-line summary;
* counts ``ticks_run`` and remembers ``last_tick`` (:meth:`tick_done`).

A subclass sets ``_initialised`` once its regions are loaded, and implements
:meth:`_commit`, :meth:`provenance` (starting from :meth:`timer_provenance`) and
:meth:`_stop_counts`.
"""
from __future__ import annotations

from spinn_emu.core.tick_kernel import TickKernel


class RecordingKernel(TickKernel):
    """Base of the kernels that record per tick and write provenance (see the module doc)."""

    #: region id of the provenance region
    provenance_region = None
    #: the provenance words in region order (``sdram_layout.*_PROVENANCE_FIELDS``)
    provenance_fields = ()

    def __init__(self, core):
        super().__init__(core)
        self.ticks_run = 0
        self.last_tick = 0
        self._pending = 0
        self._initialised = False

    # --- hooks -------------------------------------------------------------------
    def _commit(self):
        """Append the records staged by the last tick to the recording channels."""
        raise NotImplementedError

    def provenance(self) -> dict:
        raise NotImplementedError

    def _stop_counts(self) -> str:
        """The end of the "stopped after N ticks, ..." IOBUF line."""
        raise NotImplementedError

    # --- lifecycle ---------------------------------------------------------------
    def tick_done(self, t):
        """Count tick ``t`` as run (the end of :meth:`tick`)."""
        self.ticks_run += 1
        self.last_tick = t

    def end_tick(self, t):
        self._commit()

    def pause(self, t):
        if self._initialised:
            self._commit()
            self._store_provenance()

    def stop(self):
        if self._initialised:
            self._commit()
            self._store_provenance()
            self.core.log(f"{self.name}: stopped after {self.ticks_run} ticks, "
                          f"{self._stop_counts()}\n")
            self._initialised = False

    # --- provenance --------------------------------------------------------------
    def timer_provenance(self) -> dict:
        """The timer words every kernel's provenance starts with (FEC's common part)."""
        overruns = int(getattr(self.core, "overruns", 0))
        return dict(
            timer_tic_has_overrun=overruns,
            max_num_timer_tic_overrun=int(getattr(self.core, "max_overrun", min(overruns, 1))))

    def _store_provenance(self):
        p = self.provenance()
        self.write_provenance(self.provenance_region,
                              [int(p.get(f, 0)) for f in self.provenance_fields])
