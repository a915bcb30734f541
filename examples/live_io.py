"""Live spikes from a plain UDP socket, and back, on a private emulated board.

    .venv/bin/python examples/live_io.py

Loads 10 live-injector sources wired all to all onto 10 LIF neurons (each
spike in makes all ten spike once), streamed to a live packet gatherer; then,
with nothing but ``socket``, sends raw EIEIO to the injector's reverse IP
tag (board:12345) and prints the output spikes the gatherer sends back
through IP tag 1 (docs/live_io.md).  The set-up goes through host_tools
over UDP; the two loops at the end are all a client of its own needs.
"""
import socket
import struct
import time

from spinn_emu.consts import ScpCmd
from spinn_emu.protocol import sdram_layout as L
from host_tools import controller as ctl
from host_tools import simple_net as sn
from host_tools.board import private_emulator
from host_tools.machine import discover_machine
from host_tools.transport import ScpConnection

APP, RX_PORT, TAG_OUT, TAG_IN = 40, 12345, 1, 2

with private_emulator(booted=True, progress=print) as host, ScpConnection(host) as conn:
    pops = [sn.Population("inp", "injector", 10), sn.Population("out", "lif", 10, live_out=True)]
    mapping = sn.map_network(pops, [sn.Projection("inp", "out", 1.0, 8.0)],
                             discover_machine(conn), run_ticks=0,
                             pacing=L.PACING_REAL_TIME, live_tag=TAG_OUT)
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.settimeout(0.2)
    ctl.iptag_set(conn, TAG_OUT, "127.0.0.1", listener.getsockname()[1], strip=True)
    sn.load(conn, mapping, APP)
    (x, y), p = next((s.chip, s.core) for s in mapping.slices if s.pop.label == "inp")
    # reverse IP tag (protocols §3.4.9): board:RX_PORT -> SDP port 1 of the injector core
    conn.call(0, 0, 0, ScpCmd.CMD_IPTAG, (1 << 29) | (1 << 28) | (1 << 16) | (1 << 13) | (p << 8)
              | TAG_IN, (x << 24) | (y << 16) | RX_PORT, 0, n_args=1)
    sn.start(conn, APP)
    print(f"running on {host}; injecting into board port {RX_PORT} from a plain socket")

    # --- a plain client: EIEIO KEY_16 (protocols §5.3): count, type byte, then 16-bit ids
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for i in (0, 3, 7):
        out.sendto(struct.pack("<BBH", 1, 0x00, i), (host, RX_PORT))
        time.sleep(0.05)
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        try:
            raw = listener.recv(1024)
        except socket.timeout:
            continue
        # EIEIO 0x38nn from the gatherer: KEY_32 with payload prefix = tick
        count, tick = raw[0], struct.unpack_from("<I", raw, 2)[0]
        for key in struct.unpack_from(f"<{count}I", raw, 6):
            neuron = (key & 0xFFF) >> 4              # simple_net keys: base | neuron << 4 | colour
            print(f"tick {tick}: output neuron {neuron} spiked (key 0x{key:08x})")
    ctl.stop_application(conn, APP)
