"""FEC 7.4.1's system binaries for fast data movement: ``extra_monitor_support`` (one
per chip) and ``data_speed_up_packet_gatherer`` (one per Ethernet chip), emulated at
the protocol FEC's host side speaks (``data_speed_up_packet_gatherer_machine_vertex.py``,
``extra_monitor_support_machine_vertex.py``, the ``extra_monitor_scp_messages``).

Both start at START and stay RUNNING (spinnman ``ExecutableType.SYSTEM``).

Reinjection control (SCP requests on SDP port 4, to monitors and gatherer): set
router wait1/wait2 timeouts, set reinjected packet types, get status (10 words:
wait1, wait2, dropped, missed, overflows, reinjected, link dumps, processor dumps,
flags, link/processor bits), reset counters, clear, exit; all answered RC_OK. This
board's routers drop nothing, so every counter is 0. Routing-table swaps (SCP on
port 6 to a monitor: save/load application/system MC routes) are answered RC_OK; the
application table stays in place (data here does not travel as MC packets).

Data in (raw words on port 6 to the gatherer): ``SEND_DATA_TO_LOCATION (200) tid,
address, x << 16 | y, max_seq``, ``SEND_SEQ_DATA (2000) tid, seq, 260 bytes``,
``SEND_TELL (2001) tid``. At the tell the gatherer answers through its IP tag
(config word 5) ``RECEIVE_FINISHED (2003) tid`` once every sequence arrived, having
written the data to the chip by SCP WRITEs over P2P (no reply), else
``RECEIVE_MISSING_SEQ_DATA (2002) tid, seq..., 0xFFFFFFFF``. Its vcpu ``user1`` keeps
the last transaction id, which the host reads before each transfer.

Data out (raw words on port 5 to the monitor of the chip that holds the data):
``START_SENDING (100) tid, address, length``: the monitor reads its chip's memory and
streams ``seq | last << 31, tid, 264 bytes`` packets, the last one flagged;
``START_MISSING_SEQ (1000) tid, n_packets, seq...`` / ``MISSING_SEQ (1001) tid,
seq...`` resend those, then an 8-byte end marker; ``CLEAR (2000) tid`` ends it. On a
real board the stream travels as fixed-route MC packets to the gatherer, which sends
them out through its IP tag. Here it travels as SDP to the Ethernet chip's monitor
port 7, where SC&MP hands it to the core the chip's fixed route names (FEC points it at
the gatherer), which sends it out through its tag.
"""
from __future__ import annotations

import struct

import numpy as np

from spinn_emu.consts import PORT_ETH
from spinn_emu.core.app_core import KernelError
from spinn_emu.core.tick_kernel import TickKernel
from spinn_emu.memory import MemoryFault
from spinn_emu.protocol.errors import ProtocolError
from spinn_emu.protocol.sdp import SdpMessage
from spinn_emu.protocol.structs import VCPU_OFF_USER0

REINJECTION_PORT = 4
DATA_SPEED_UP_PORT = 5            # data out
DATA_IN_SPEED_UP_PORT = 6
#: SC&MP's port for the last hop of the emulated fixed-route stream (see above)
FIXED_ROUTE_PORT = 7

# ReinjectorSCPCommands
SET_WAIT1, SET_WAIT2, SET_PACKET_TYPES, GET_STATUS, RESET_COUNTERS, EXIT, CLEAR = range(7)
# SpeedupInSCPCommands
SAVE_APP_ROUTES, LOAD_APP_ROUTES, LOAD_SYSTEM_ROUTES = 6, 7, 8
# data in / out commands (raw words)
SEND_DATA_TO_LOCATION, SEND_SEQ_DATA, SEND_TELL = 200, 2000, 2001
RECEIVE_MISSING_SEQ_DATA, RECEIVE_FINISHED = 2002, 2003
START_SENDING, START_MISSING_SEQ, MISSING_SEQ, OUT_CLEAR = 100, 1000, 1001, 2000

DATA_IN_BYTES = 65 * 4            # WORDS_IN_FULL_PACKET_WITH_KEY
DATA_OUT_BYTES = 66 * 4           # WORDS_PER_FULL_PACKET_WITH_SEQUENCE_NUM
LAST_FLAG = 0x80000000
MISSING_END = 0xFFFFFFFF
MAX_MISSING_PER_PACKET = 66
SCP_WRITE_CHUNK = 256
#: the most one transfer may move (a chip's SDRAM is 128 MiB; more is a bad request,
#: dropped, so a stray datagram cannot stall the chip's loop)
MAX_TRANSFER_BYTES = 1 << 27
MAX_IN_SEQ = MAX_TRANSFER_BYTES // DATA_IN_BYTES
GATHERER_TAG_WORD = 5             # CONFIG region word: the IP tag
FLAG_MC, FLAG_P2P, FLAG_NN, FLAG_FR = 1, 2, 4, 8     # DPRIFlags


def _scp(msg):
    from spinn_emu.protocol.scp import decode_request
    try:
        return decode_request(msg.data)
    except ProtocolError:
        return None


class _Reinjector:
    """The reinjection-control part both binaries answer."""

    def _reinjection_init(self):
        self.wait1 = self.wait2 = 0
        self.dpri_flags = FLAG_MC | FLAG_P2P | FLAG_NN | FLAG_FR

    def _reply(self, msg, req, rep):
        from spinn_emu.core.scamp.dispatch import Ctx
        Ctx(self.core.chip, msg, req.seq, self.core.p).finish(rep)

    def _reinjection(self, msg):
        from spinn_emu.consts import ScpRc
        from spinn_emu.core.scamp.dispatch import err, ok
        req = _scp(msg)
        if req is None:
            return
        c = req.cmd_rc
        if c == SET_WAIT1:
            self.wait1 = req.arg1 & 0xFF
        elif c == SET_WAIT2:
            self.wait2 = req.arg1 & 0xFF
        elif c == SET_PACKET_TYPES:
            nn = req.data[0] if req.data else 0
            self.dpri_flags = ((FLAG_MC if req.arg1 else 0) | (FLAG_P2P if req.arg2 else 0)
                               | (FLAG_FR if req.arg3 else 0) | (FLAG_NN if nn else 0))
        elif c == GET_STATUS:
            words = [self.wait1, self.wait2, 0, 0, 0, 0, 0, 0, self.dpri_flags, 0]
            self._reply(msg, req, ok(data=struct.pack("<10I", *words)))
            return
        elif c not in (RESET_COUNTERS, EXIT, CLEAR):
            self._reply(msg, req, err(ScpRc.RC_CMD))
            return
        self._reply(msg, req, ok())


class _SystemKernel(_Reinjector, TickKernel):
    #: app_core: START puts it in RUNNING, where it stays (a system binary); it is
    #: outside the tick engine's lockstep and its 1 kHz timer does nothing
    system_running = True
    lockstep = False

    def initialise(self):
        self._reinjection_init()

    def tick(self, *unused):
        pass

    def on_signal(self, sig):
        pass

    def stop(self):
        pass


class ExtraMonitor(_SystemKernel):
    name = "extra_monitor"

    def initialise(self):
        super().initialise()
        self.out = None                 # (tid, bytes) of the stream being sent

    def on_sdp(self, msg):
        port = msg.dest_port
        if port == REINJECTION_PORT:
            self._reinjection(msg)
        elif port == DATA_IN_SPEED_UP_PORT:
            from spinn_emu.core.scamp.dispatch import ok
            req = _scp(msg)
            if req is not None:
                self._reply(msg, req, ok())      # route-table swaps: nothing to swap here
        elif port == DATA_SPEED_UP_PORT:
            self._data_out(bytes(msg.data))

    # --- data out --------------------------------------------------------------------
    def _data_out(self, data):
        if len(data) < 8:
            return
        cmd, tid = struct.unpack_from("<II", data)
        if cmd == START_SENDING and len(data) >= 16:
            addr, length = struct.unpack_from("<II", data, 8)
            if length > MAX_TRANSFER_BYTES:
                self.core.log(f"extra_monitor: data out of {length} bytes refused\n")
                return
            try:
                block = bytes(self.core.chip.mem.read(addr, length)) if length else b""
            except MemoryFault as e:
                self.core.log(f"extra_monitor: data out refused: {e}\n")
                return
            self.out = (tid, block)
            n = self._n_seq(len(block))
            for seq in range(n):
                self._send_seq(seq, last=seq == n - 1)
        elif cmd in (START_MISSING_SEQ, MISSING_SEQ) and self.out and self.out[0] == tid:
            first = 12 if cmd == START_MISSING_SEQ else 8
            seqs = struct.unpack_from(f"<{(len(data) - first) // 4}I", data, first)
            n = self._n_seq(len(self.out[1]))
            for seq in seqs:
                if seq < n:
                    self._send_seq(seq, last=False)
            self._send(struct.pack("<II", LAST_FLAG | n, tid))   # the end marker
        elif cmd == OUT_CLEAR:
            self.out = None

    @staticmethod
    def _n_seq(length):
        return max(1, -(-length // DATA_OUT_BYTES))

    def _send_seq(self, seq, last):
        tid, block = self.out
        chunk = block[seq * DATA_OUT_BYTES:(seq + 1) * DATA_OUT_BYTES]
        self._send(struct.pack("<II", seq | (LAST_FLAG if last else 0), tid) + chunk)

    def _send(self, payload):
        chip = self.core.chip
        ex, ey = getattr(chip.machine, "eth_chip", (0, 0))
        chip.route_sdp(SdpMessage(0x07, 0, FIXED_ROUTE_PORT << 5, (DATA_SPEED_UP_PORT << 5)
                                  | self.core.p, ex, ey, chip.x, chip.y, payload))


class DataSpeedUpGatherer(_SystemKernel):
    name = "data_speed_up_gatherer"

    def initialise(self):
        super().initialise()
        try:                                     # the FEC data-spec table (user0)
            words = np.frombuffer(self.region_bytes(0), "<u4")
            self.tag = int(words[GATHERER_TAG_WORD]) if words.size > GATHERER_TAG_WORD else 0
        except KernelError:                      # no config: no tag to answer through
            self.tag = 0
        self.tid = 0
        self.core.write_vcpu(VCPU_OFF_USER0 + 4, 0)
        self.din = None                          # [tid, address, x, y, max_seq, {seq: bytes}]

    def on_sdp(self, msg):
        port = msg.dest_port
        if port == REINJECTION_PORT:
            self._reinjection(msg)
        elif port == DATA_IN_SPEED_UP_PORT:
            self._data_in(bytes(msg.data))
        elif port == FIXED_ROUTE_PORT:
            self._out(bytes(msg.data))           # a data-out stream packet: to the host

    def _out(self, payload):
        chip = self.core.chip
        chip.route_sdp(SdpMessage(0x07, self.tag, PORT_ETH, (1 << 5) | self.core.p,
                                  chip.x, chip.y, chip.x, chip.y, payload))

    def _data_in(self, data):
        if len(data) < 8:
            return
        cmd, tid = struct.unpack_from("<II", data)
        if cmd == SEND_DATA_TO_LOCATION and len(data) >= 20:
            addr, xy, max_seq = struct.unpack_from("<III", data, 8)
            if max_seq >= MAX_IN_SEQ:
                self.core.log(f"data_speed_up_packet_gatherer: {max_seq + 1} sequences "
                              "refused\n")
                self.din = None
                return
            self.din = [tid, addr, xy >> 16, xy & 0xFFFF, max_seq, {}]
        elif cmd == SEND_SEQ_DATA and len(data) >= 12 and self.din and self.din[0] == tid:
            seq, = struct.unpack_from("<I", data, 8)
            if seq <= self.din[4]:
                self.din[5][seq] = data[12:]
        elif cmd == SEND_TELL and self.din and self.din[0] == tid:
            missing = [s for s in range(self.din[4] + 1) if s not in self.din[5]]
            if missing:
                for i in range(0, len(missing), MAX_MISSING_PER_PACKET):
                    part = missing[i:i + MAX_MISSING_PER_PACKET]
                    end = [MISSING_END] if i + MAX_MISSING_PER_PACKET >= len(missing) else []
                    self._out(struct.pack(f"<{2 + len(part) + len(end)}I",
                                          RECEIVE_MISSING_SEQ_DATA, tid, *part, *end))
                return
            _, addr, x, y, max_seq, parts = self.din
            block = b"".join(parts[s] for s in range(max_seq + 1))
            self._write(x, y, addr, block)
            self.din = None
            self.tid = tid
            self.core.write_vcpu(VCPU_OFF_USER0 + 4, tid)
            self._out(struct.pack("<II", RECEIVE_FINISHED, tid))

    def _write(self, x, y, addr, block):
        """The data to chip (x, y): locally, or by SCP WRITEs over P2P (no reply), which
        reach it before any later request of the host."""
        chip = self.core.chip
        if (x, y) == (chip.x, chip.y):
            try:
                chip.mem.write(addr, block)
            except MemoryFault as e:
                self.core.log(f"data_speed_up_packet_gatherer: write refused: {e}\n")
            return
        from spinn_emu.protocol.scp import ScpRequest, encode_request
        for off in range(0, len(block), SCP_WRITE_CHUNK):
            part = block[off:off + SCP_WRITE_CHUNK]
            req = encode_request(ScpRequest(3, 0, addr + off, len(part), 0, part))  # CMD_WRITE
            chip.route_sdp(SdpMessage(0x07, 0, 0, (DATA_IN_SPEED_UP_PORT << 5) | self.core.p,
                                      x, y, chip.x, chip.y, req))
