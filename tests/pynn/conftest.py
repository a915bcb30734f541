"""PyNN 0.13's own system scenarios on host_tools.pynn (tests/pynn/README.md).

Every scenario collected here runs on the board (a private emulator per test
process, as a PyNN user gets one) except those in :data:`SKIPPED`, each with the
reason: the features the board does not offer. The scenario files are PyNN's,
unchanged; fixtures.py names our backend instead of pyNN.<simulator>.
"""
import pytest

_CURRENT = "current sources (DCSource, StepCurrentSource, ...) are not emulated"
_STDP = "plastic / stochastic synapses (TsodyksMarkram, STDP) are not emulated"
_DT = "time steps below 0.1 ms (the board runs 0.1 to 1.0 ms, as sPyNNaker)"
_MODEL = "cell types the board does not run"
_DELAY = ("random delays above 16 time steps (up to 1.7 ms at 0.1 ms): delay extensions are "
          "not emulated for host_tools networks")
SKIPPED = {
    "test_cell_types.py::test_EIF_cond_alpha_isfa_ista": _MODEL + " (EIF_cond_alpha_isfa_ista)",
    "test_cell_types.py::test_HH_cond_exp": _MODEL + " (HH_cond_exp)",
    "test_cell_types.py::test_SpikeSourceGamma": _MODEL + " (SpikeSourceGamma)",
    "test_cell_types.py::test_SpikeSourcePoissonRefractory": _MODEL + " (SpikeSourcePoissonRefractory)",
    "test_cell_types.py::test_composed_neuron_model_homogeneous_receptors":
        _MODEL + " (PointNeuron / AdExp)",
    "test_cell_types.py::test_update_SpikeSourceArray":
        "SpikeSourceArray times changed between runs (the board loads them once per reset)",
    "test_connection_handling.py::test_issue652": _STDP,
    "test_connectors.py::test_all_to_all_tsodyksmarkram": _STDP,
    "test_connectors.py::test_fixed_number_pre_no_replacement": _DELAY,
    "test_connectors.py::test_fixed_number_post_no_replacement": _DELAY,
    "test_scenario3.py::test_scenario3": _STDP + " (additive STDP)",
    "test_connectors.py::test_fixed_number_pre_with_replacement_heterogeneous_parameters":
        _STDP,
    "test_connectors.py::test_fixed_number_post_with_replacement_heterogeneous_parameters":
        _STDP,
    "test_electrodes.py": _CURRENT,
    "test_parameter_handling.py::test_set_synaptic_parameters_fully_connected": _STDP,
    "test_parameter_handling.py::test_set_synaptic_parameters_partially_connected": _STDP,
    "test_parameter_handling.py::test_set_synaptic_parameters_multiply_connected": _STDP,
    "test_parameter_handling.py::test_issue505": _DT,
    "test_procedural_api.py::test_ticket195": _DT,
    "test_recording.py::test_reset_recording":
        "N + 1 samples for an N-step run (NEURON / Brian2's convention; not run for NEST): "
        "the board records N, the state at the start of each step, as sPyNNaker",
    "test_recording.py::test_sampling_interval":
        "N / k + 1 samples (NEST's convention): the board records N / k, from the start of "
        "each sampled step, as sPyNNaker",
    "test_recording.py::test_record_vm_and_gsyn_from_assembly": _MODEL + " (EIF_cond_exp_isfa_ista)",
    "test_recording.py::test_issue259": _DT,
    "test_recording.py::test_record_with_filename": _CURRENT,
    "test_recording.py::test_issue499": _CURRENT,
    "test_scenario1.py::test_scenario1a": _MODEL + " (IF_cond_alpha)",
    "test_scenario2.py::test_scenario2": _DT + "; and DCSource",
    "test_scenario4.py::test_scenario4": _MODEL + " (EIF_cond_exp_isfa_ista)",
    "test_scenario5.py::test_scenario5": "multicompartment models (Arbor / NEURON only)",
    "test_synapse_types.py::test_simple_stochastic_synapse": _STDP,
    "test_ticket166.py::test_ticket166": _DT,
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        if "tests/pynn/scenarios" not in str(item.fspath).replace("\\", "/"):
            continue
        item.add_marker(pytest.mark.board)
        name = f"{item.fspath.basename}::{item.originalname}"
        reason = SKIPPED.get(name) or SKIPPED.get(item.fspath.basename)
        if reason:
            item.add_marker(pytest.mark.skip(reason=f"not on the board: {reason}"))
