"""Wire formats shared by the emulator and the host tools.

Every format is a ``construct`` definition; each module wraps its definitions
in small pure functions (bytes <-> dataclass/Container). Decoders raise
:class:`ProtocolError` for truncated, oversized or inconsistent input.
"""
from spinn_emu.protocol.errors import ProtocolError

__all__ = ["ProtocolError"]
