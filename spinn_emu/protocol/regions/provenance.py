"""PROVENANCE words (FEC simulation_provenance + sPyNNaker c_main.c)."""
from __future__ import annotations

from typing import Mapping, Sequence


from .common import _need, _pack, _words


# ---------------------------------------------------------------------------
# PROVENANCE (FEC simulation_provenance + sPyNNaker c_main.c combined_provenance)
# ---------------------------------------------------------------------------

#: FEC ``struct simulation_provenance`` (ProvidesProvenanceDataFromMachineImpl)
FEC_PROVENANCE_FIELDS = ("transmission_event_overflow", "callback_queue_overloads",
                         "dma_queue_overloads", "user_queue_overloads",
                         "timer_tic_has_overrun", "max_num_timer_tic_overrun")
#: sPyNNaker NeuronProvenance + SynapseProvenance + SpikeProcessingProvenance + MainProvenance
SPYNNAKER_NEURON_PROVENANCE_FIELDS = (
    "current_timer_tick", "n_tdma_misses", "earliest_send", "latest_send",
    "n_pre_synaptic_events", "n_saturations", "n_plastic_saturations", "n_ghost_searches",
    "n_failed_bitfield_reads", "n_invalid_pop_table_hits", "n_filtered_by_bitfield",
    "n_skipped_synapses", "n_late_spikes", "max_late_spike",
    "n_buffer_overflows", "n_dmas_complete", "n_spikes_processed", "n_rewires",
    "n_late_packets", "max_size_input_buffer",
    "max_background_queued", "n_background_overloads")
#: ours, after sPyNNaker's 28 words
EMU_NEURON_PROVENANCE_FIELDS = ("ticks_run", "packets_received", "spikes_received",
                                "spikes_late", "rows_out_of_range", "spikes_sent")
NEURON_PROVENANCE_FIELDS = (FEC_PROVENANCE_FIELDS + SPYNNAKER_NEURON_PROVENANCE_FIELDS
                            + EMU_NEURON_PROVENANCE_FIELDS)
NEURON_PROVENANCE_SIZE = 4 * len(NEURON_PROVENANCE_FIELDS)   #: bytes to reserve (136)

POISSON_PROVENANCE_FIELDS = (FEC_PROVENANCE_FIELDS + ("times_tdma_fell_behind",)
                             + ("ticks_run", "spikes_generated", "packets_sent",
                                "rate_changes_applied", "rate_changes_dropped"))
POISSON_PROVENANCE_SIZE = 4 * len(POISSON_PROVENANCE_FIELDS)  #: bytes to reserve (48)


def build_provenance(values: Mapping[str, int], fields: Sequence[str]) -> bytes:
    return _pack([int(values.get(f, 0)) for f in fields])


def parse_provenance(raw, fields: Sequence[str] = NEURON_PROVENANCE_FIELDS) -> dict:
    w = _words(raw, "provenance")
    _need(w, len(fields), "provenance")
    return {f: int(w[i]) for i, f in enumerate(fields)}
