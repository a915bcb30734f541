"""The single exception every decoder raises."""


class ProtocolError(ValueError):
    """A datagram or structure could not be decoded; the message says why."""
