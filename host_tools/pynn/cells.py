"""The standard cell types the board runs, as PyNN 0.13 defines them, with identity
translations: the board's network description (host_tools.network) uses PyNN's names
and units, and the mapping converts them to the chip's s16.15 as sPyNNaker does.

* IF_curr_exp -> the ``lif`` kernel (sPyNNaker's IF_curr_exp);
* IF_cond_exp -> ``lif_cond`` (IF_cond_exp);
* Izhikevich -> ``izk`` (IZK_curr_exp: sPyNNaker's Izhikevich has exponential current
  synapses, so it takes tau_syn_E / tau_syn_I, default 5 ms, besides PyNN's a, b, c, d,
  i_offset; NEST's izhikevich has delta synapses instead);
* SpikeSourcePoisson -> ``poisson`` (rate, start, duration);
* SpikeSourceArray -> ``array``;
* SpikeInjector (host_tools.pynn.external_devices) -> ``injector``.

Every other standard type of PyNN is rejected when a population is created
(:func:`unsupported`).
"""
from pyNN import errors
from pyNN.standardmodels import build_translations, cells

#: PyNN cell type name -> the board's model (host_tools.network.MODELS)
MODEL_OF = {"IF_curr_exp": "lif", "IF_cond_exp": "lif_cond", "Izhikevich": "izk",
            "SpikeSourcePoisson": "poisson", "SpikeSourceArray": "array",
            "SpikeInjector": "injector"}
SUPPORTED = ("IF_curr_exp", "IF_cond_exp", "Izhikevich", "SpikeSourcePoisson",
             "SpikeSourceArray")


def _identity(cls, extra=()):
    return build_translations(*[(n, n) for n in list(cls.default_parameters) + list(extra)])


class IF_curr_exp(cells.IF_curr_exp):
    __doc__ = cells.IF_curr_exp.__doc__
    translations = _identity(cells.IF_curr_exp)


class IF_cond_exp(cells.IF_cond_exp):
    __doc__ = cells.IF_cond_exp.__doc__
    translations = _identity(cells.IF_cond_exp)


class Izhikevich(cells.Izhikevich):
    __doc__ = cells.Izhikevich.__doc__
    default_parameters = dict(cells.Izhikevich.default_parameters, tau_syn_E=5.0,
                              tau_syn_I=5.0)
    units = dict(cells.Izhikevich.units, tau_syn_E="ms", tau_syn_I="ms")
    receptor_types = ("excitatory", "inhibitory")
    translations = _identity(cells.Izhikevich, ("tau_syn_E", "tau_syn_I"))


class SpikeSourcePoisson(cells.SpikeSourcePoisson):
    __doc__ = cells.SpikeSourcePoisson.__doc__
    translations = _identity(cells.SpikeSourcePoisson)


class SpikeSourceArray(cells.SpikeSourceArray):
    __doc__ = cells.SpikeSourceArray.__doc__
    translations = _identity(cells.SpikeSourceArray)


def unsupported(name, runs=None):
    """A stand-in for a PyNN standard type the board does not run: creating it raises
    NotImplementedError naming it and what is supported."""
    runs = runs or (f"its cell types are {', '.join(SUPPORTED)} (and SpikeInjector for "
                    "live input)")

    def create(*args, **kwargs):
        raise NotImplementedError(
            f"{name} is not supported by the emulated SpiNNaker board; {runs}")
    create.__name__ = name
    create.__doc__ = f"Not supported on the board: {name}."
    return create


#: PyNN 0.13's other standard cell types
UNSUPPORTED = ("IF_curr_alpha", "IF_curr_delta", "IF_cond_alpha", "IF_facets_hardware1",
               "HH_cond_exp", "EIF_cond_alpha_isfa_ista", "EIF_cond_exp_isfa_ista",
               "IF_cond_exp_gsfa_grr", "SpikeSourceGamma", "SpikeSourcePoissonRefractory",
               "SpikeSourceInhGamma", "GIF_cond_exp", "AdExp", "LIF", "PointNeuron")


def check_supported(celltype):
    """Raise for a cell type that is not one of ours (a native or foreign type)."""
    if type(celltype).__name__ not in MODEL_OF or not type(celltype).__module__.startswith(
            "host_tools.pynn"):
        raise errors.InvalidModelError(
            f"{type(celltype).__name__} is not a cell type of host_tools.pynn; the board "
            f"runs {', '.join(SUPPORTED)}")
