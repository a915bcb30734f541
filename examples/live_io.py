"""Live spikes from a plain UDP socket, and back, on a private emulated board.

    .venv/bin/python examples/live_io.py

Loads examples/live.toml (20 live-injector ids, one to one onto 20 LIF neurons
streamed to the live packet gatherer) with host_tools; then, with nothing but
``socket``, sends raw EIEIO to the injector's reverse IP tag (board:12345) and
prints the output spikes the gatherer sends back through IP tag 1
(docs/live_io.md). The two loops at the end are all a client of its own needs.
"""
import os
import socket
import struct
import time

from spinn_emu.consts import Signal
from spinn_emu.protocol import regions as L
from host_tools import application as app
from host_tools import controller as ctl
from host_tools.board import private_emulator
from host_tools.live import LiveEndpoints
from host_tools.machine import discover_machine
from host_tools.mapping import map_network
from host_tools.netfile import load_network

APP = 40
NET = os.path.join(os.path.dirname(os.path.abspath(__file__)), "live.toml")

with private_emulator(booted=True, progress=print) as host:
    from host_tools.transport import ScpConnection
    with ScpConnection(host) as conn:
        m = map_network(load_network(NET), discover_machine(conn), run_ticks=0,
                        pacing=L.PACING_REAL_TIME)
        listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        listener.bind(("127.0.0.1", 0))
        listener.settimeout(0.2)
        ctl.iptag_set(conn, m.live_tag, "127.0.0.1", listener.getsockname()[1], strip=True)
        app.load(conn, m, APP)
        ep = LiveEndpoints.of(m)
        ep.set_reverse_tags(conn)                # board:12345 -> the injector core
        ctl.send_signal(conn, Signal.SIG_SYNC0, APP)
        port = ep.injectors["cmd"][0]
        print(f"running on {host}; injecting into board port {port} from a plain socket")

        # --- a plain client: EIEIO KEY_16 (protocols §5.3): count, type byte, 16-bit ids
        out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for i in (0, 3, 7):
            out.sendto(struct.pack("<BBH", 1, 0x00, i), (host, port))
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
                neuron = (key & 0xFFF) >> 4          # host_tools keys: base | neuron << 4 | colour
                print(f"tick {tick}: output neuron {neuron} spiked (key 0x{key:08x})")
        ctl.stop_application(conn, APP)
