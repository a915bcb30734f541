"""Host-side fixed-point encoders: what sPyNNaker / FEC ``DataType`` write, plain Python.

The one implementation of the host rules (no numba, so the protocol package can use it);
:mod:`spinn_emu.core.kernels.fixed` re-exports these under the same names next to the
chip-side numba arithmetic, and :mod:`spinn_emu.protocol.regions` builds its
``encode_*`` region encoders on them.

* ``s1615``, ``u032``, ``u1616``: ``round(Decimal(str(value)) * 2**frac_bits)``, i.e.
  half-even on the decimal string, as FEC's ``DataType`` does;
* ``u3232``: ``numpy.round(value * 2**32)`` as the 7.4.1 host does.

Out-of-range values raise :class:`~spinn_emu.protocol.errors.ProtocolError` (a
``ValueError``).
"""
from __future__ import annotations

from decimal import Decimal

import numpy as np

from spinn_emu.protocol.errors import ProtocolError

__all__ = ["s1615", "u032", "u1616", "u3232", "to_signed32", "from_s1615"]


def _decimal_round(value, scale: int) -> int:
    # Python's round() on a Decimal rounds half to even, as FEC's DataType does
    return int(round(Decimal(str(value)) * scale))


def s1615(value) -> int:
    """float -> S1615 word value (signed int), half-even on the decimal string."""
    v = _decimal_round(value, 1 << 15)
    if not -(1 << 31) <= v <= (1 << 31) - 1:
        raise ProtocolError(f"{value!r} is outside the S1615 range")
    return v


def u032(value) -> int:
    """float -> U032 word (e.g. 0.001 -> 4294967)."""
    v = _decimal_round(value, 1 << 32)
    if not 0 <= v <= 0xFFFFFFFF:
        raise ProtocolError(f"{value!r} is outside the U032 range")
    return v


def u1616(value) -> int:
    """float -> U1616 word."""
    v = _decimal_round(value, 1 << 16)
    if not 0 <= v <= 0xFFFFFFFF:
        raise ProtocolError(f"{value!r} is outside the U1616 range")
    return v


def u3232(value) -> int:
    """float -> U3232 (64-bit) value, ``numpy.round(v * 2**32)`` as the host does."""
    v = int(np.round(np.float64(value) * 2.0 ** 32))
    if not 0 <= v <= 0xFFFFFFFFFFFFFFFF:
        raise ProtocolError(f"{value!r} is outside the U3232 range")
    return v


def to_signed32(word: int) -> int:
    """Reinterpret a 32-bit word (0..2**32-1) as a signed int32 value."""
    word &= 0xFFFFFFFF
    return word - (1 << 32) if word & 0x80000000 else word


def from_s1615(bits: int) -> float:
    """Raw s16.15 bits -> float (for display only)."""
    return to_signed32(bits) / 32768.0
