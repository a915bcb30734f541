"""Per-core parts of the emulated SpiNNaker chip (kernels, SC&MP, application cores)."""
