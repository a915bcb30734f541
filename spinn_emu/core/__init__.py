"""Per-core parts of the emulated SpiNNaker chip (kernels, SC&MP, application cores)."""
from spinn_emu.numba_cache import use_source_cache

use_source_cache()
