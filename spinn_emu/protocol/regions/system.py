"""The SYSTEM region (every kernel): FEC's simulation header and our timing contract."""
from __future__ import annotations

import hashlib
from dataclasses import dataclass

from construct import Int32ul, Struct

from spinn_emu.protocol.errors import ProtocolError


# ---------------------------------------------------------------------------
# SYSTEM region (both kernels): FEC's simulation header + our timing contract
# ---------------------------------------------------------------------------

PACING_REAL_TIME = 0
PACING_FAST = 1
#: spinnman ``SDP_PORTS.RUNNING_COMMAND_SDP_PORT`` (3; INPUT_BUFFERING is 1, OUTPUT_BUFFERING
#: 2): FEC's simulation control port, also what the app core listens on
RUNNING_COMMAND_SDP_PORT = 3

SystemStruct = Struct(
    # -- FEC simulation_utilities.get_simulation_header_array (3 words) --
    "application_magic_number" / Int32ul,   # 0 first 32 bits of md5(binary name)
    "timer_period_us" / Int32ul,            # 4 hardware timer period = dt_us * time_scale_factor
    "control_sdp_port" / Int32ul,           # 8 RUNNING_COMMAND_SDP_PORT (3)
    # -- ours (FEC's C struct has an unused 4th word here; the 7.4.1 host writes 3) --
    "time_scale_factor" / Int32ul,          # 12 >= 1; dt_us = timer_period_us / tsf
    "run_ticks" / Int32ul,                  # 16 0 = run until stopped
    "pacing" / Int32ul,                     # 20 0 real time, 1 as fast as possible
)
SYSTEM_REGION_SIZE = SystemStruct.sizeof()   #: 24 bytes
#: an optional 7th word of flags (a 24-byte region has none)
SYSTEM_FLAGS_OFFSET = SYSTEM_REGION_SIZE
#: flag: the recording channels start empty at every run, as FEC's ``recording_reset`` at
#: resume (the host extracts each run's records after it; host_tools.pynn does)
FLAG_RECORDING_PER_RUN = 1 << 0
SYSTEM_FLAGS = FLAG_RECORDING_PER_RUN


def application_magic(kernel: str) -> int:
    """Our ``application_magic_number``: first 32 bits of md5(kernel name), the rule FEC
    applies to the binary name (``pacman.utilities.utility_calls.md5``)."""
    return int(hashlib.md5(kernel.encode()).hexdigest()[:8], 16)


@dataclass(frozen=True)
class SystemConfig:
    application_magic_number: int
    timer_period_us: int
    control_sdp_port: int
    time_scale_factor: int
    run_ticks: int
    pacing: int
    flags: int = 0

    @property
    def dt_us(self) -> float:
        return self.timer_period_us / self.time_scale_factor


#: FEC's own header, as the 7.4.1 host writes it for its binaries (3 words)
FecSystemStruct = Struct(
    "application_magic_number" / Int32ul,   # md5(binary name without .aplx)[:8]
    "timer_period_us" / Int32ul,            # hardware time step (dt x time_scale_factor)
    "control_sdp_port" / Int32ul,           # RUNNING_COMMAND_SDP_PORT
)
FEC_SYSTEM_REGION_SIZE = FecSystemStruct.sizeof()   #: 12 bytes


def parse_fec_system_region(raw, binary: str) -> SystemConfig:
    """The SYSTEM region FEC 7.4.1 writes for a real binary (``binary``: its application
    name). A real board runs in real time; the run length comes by SDP CMD_RUNTIME."""
    raw = bytes(raw)
    if len(raw) < FEC_SYSTEM_REGION_SIZE:
        raise ProtocolError(f"system region: {len(raw)} bytes, {FEC_SYSTEM_REGION_SIZE} needed "
                            "(FEC's simulation header)")
    s = FecSystemStruct.parse(raw[:FEC_SYSTEM_REGION_SIZE])
    if s.application_magic_number != application_magic(binary):
        raise ProtocolError(f"system region application magic 0x{s.application_magic_number:08x}"
                            f" is not {binary!r}'s 0x{application_magic(binary):08x}")
    if s.timer_period_us == 0:
        raise ProtocolError("system region: timer period 0")
    return SystemConfig(s.application_magic_number, s.timer_period_us, s.control_sdp_port,
                        1, 0, PACING_REAL_TIME)


def build_system_region(kernel: str, timer_period_us: int = 1000, time_scale_factor: int = 1,
                        run_ticks: int = 0, pacing: int = PACING_REAL_TIME,
                        flags: int = 0) -> bytes:
    """The SYSTEM region for ``kernel`` ("lif", "izk", "poisson"); with ``flags``
    (:data:`FLAG_RECORDING_PER_RUN`) a 7th word carries them.

    ``timer_period_us`` is FEC's hardware timer period, i.e. the simulation time step in
    µs already multiplied by ``time_scale_factor`` (wall-clock µs per tick in real time).
    """
    if time_scale_factor < 1 or timer_period_us < 1:
        raise ProtocolError("timer_period_us and time_scale_factor must be >= 1")
    if pacing not in (PACING_REAL_TIME, PACING_FAST):
        raise ProtocolError(f"pacing {pacing} is neither 0 (real time) nor 1 (fast)")
    if flags & ~SYSTEM_FLAGS:
        raise ProtocolError(f"system flags 0x{flags:x}: only 0x{SYSTEM_FLAGS:x} are defined")
    raw = SystemStruct.build(dict(
        application_magic_number=application_magic(kernel), timer_period_us=timer_period_us,
        control_sdp_port=RUNNING_COMMAND_SDP_PORT, time_scale_factor=time_scale_factor,
        run_ticks=run_ticks, pacing=pacing))
    return raw + flags.to_bytes(4, "little") if flags else raw


def parse_system_region(raw, kernel: str | None = None) -> SystemConfig:
    raw = bytes(raw)
    if len(raw) < SYSTEM_REGION_SIZE:
        raise ProtocolError(f"system region: {len(raw)} bytes, {SYSTEM_REGION_SIZE} needed "
                            "(FEC's 3-word header + time_scale_factor, run_ticks, pacing)")
    s = SystemStruct.parse(raw[:SYSTEM_REGION_SIZE])
    if kernel is not None and s.application_magic_number != application_magic(kernel):
        raise ProtocolError(f"system region application magic 0x{s.application_magic_number:08x}"
                            f" is not {kernel!r}'s 0x{application_magic(kernel):08x}")
    if s.timer_period_us == 0:
        raise ProtocolError("system region: timer period 0")
    if s.time_scale_factor == 0:
        raise ProtocolError("system region: time_scale_factor 0")
    if s.pacing not in (PACING_REAL_TIME, PACING_FAST):
        raise ProtocolError(f"system region: pacing {s.pacing} is neither 0 nor 1")
    flags = (int.from_bytes(raw[SYSTEM_FLAGS_OFFSET:SYSTEM_FLAGS_OFFSET + 4], "little")
             if len(raw) >= SYSTEM_FLAGS_OFFSET + 4 else 0)
    if flags & ~SYSTEM_FLAGS:
        raise ProtocolError(f"system region: flags 0x{flags:x} (defined: 0x{SYSTEM_FLAGS:x})")
    return SystemConfig(s.application_magic_number, s.timer_period_us, s.control_sdp_port,
                        s.time_scale_factor, s.run_ticks, s.pacing, flags)
