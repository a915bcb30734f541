"""Bit-exact fixed-point kernels of the sPyNNaker applications.

* :mod:`.fixed` -- s16.15 / u0.32 arithmetic, expk/expulr, sqrtk, norminv_urt, encoders;
* :mod:`.exp_synapse` -- the exponential synapse shared by the neuron models;
* :mod:`.lif` -- IF_curr_exp;
* :mod:`.lif_cond` -- IF_cond_exp;
* :mod:`.izk` -- IZK_curr_exp;
* :mod:`.poisson` -- SpikeSourcePoisson.

See docs/kernels.md for the interfaces the chip/tick engine calls.
"""
