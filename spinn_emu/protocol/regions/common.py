"""Helpers every region codec uses: words, bit counts, the host's fixed-point encoders."""
from __future__ import annotations

import math

import numpy as np

from spinn_emu.protocol.errors import ProtocolError
from spinn_emu.protocol.fixed_encoding import s1615, u032, u1616, u3232


def _words(raw, what: str) -> np.ndarray:
    raw = bytes(raw)
    if len(raw) % 4:
        raise ProtocolError(f"{what}: {len(raw)} bytes is not a whole number of words")
    return np.frombuffer(raw, dtype="<u4").astype(np.uint32)


def _need(words: np.ndarray, n: int, what: str) -> None:
    if words.size < n:
        raise ProtocolError(f"{what}: {words.size} words, at least {n} needed")


def _pack(words) -> bytes:
    return np.asarray([int(w) & 0xFFFFFFFF for w in words], dtype="<u4").tobytes()


def get_n_bits(n_values: int) -> int:
    """sPyNNaker ``utility_calls.get_n_bits``: bits to express ``n_values`` values
    (0 -> 0, 1 -> 1, else ceil(log2(n)))."""
    if n_values <= 0:
        return 0
    if n_values == 1:
        return 1
    return int(math.ceil(math.log2(n_values)))


def bit_field_words(n_bits: int) -> int:
    """spinn_common ``get_bit_field_size``: words holding ``n_bits`` bits."""
    return (n_bits + 31) // 32


# ---------------------------------------------------------------------------
# Fixed-point host encoders (spinn_emu.protocol.fixed_encoding, shared with kernels/fixed.py)
# ---------------------------------------------------------------------------

encode_u032 = u032      #: float -> U032 word, half-even on the decimal string, range-checked
encode_u1616 = u1616    #: float -> U1616 word, half-even on the decimal string, range-checked
encode_u3232 = u3232    #: float -> U3232 (64-bit), ``numpy.round(v * 2**32)`` as the 7.4.1 host


def encode_s1615(value) -> int:
    """float -> S1615 word (0..2**32-1), half-even on the decimal string, range-checked."""
    return s1615(value) & 0xFFFFFFFF
