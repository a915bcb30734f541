"""spinn_emu: a software SpiNN-3 board.

Importing this package is light: host code may import :mod:`spinn_emu.protocol`
and :mod:`spinn_emu.consts` without pulling in numba or the emulator.
"""
__version__ = "0.1.0"
