"""Boot protocol on UDP 54321 (protocols §4): goldens, the real spinnman/rig packet
sequences, the embedded sv, rejections."""
import collections
import collections.abc
import inspect
import struct
import types

import pytest
from spinnman.messages.spinnaker_boot import SpinnakerBootMessage, SpinnakerBootOpCode
from spinnman.messages.spinnaker_boot import spinnaker_boot_messages as sm_boot
from spinnman.messages.spinnaker_boot.system_variable_boot_values import (
    SystemVariableBootValues, SystemVariableDefinition)

from spinn_emu.consts import BOOT_LED0_SPINN3
from spinn_emu.protocol.boot import (
    BOOT_BLOCK_BYTES, BOOT_HDR, BOOT_SV_LENGTH, BOOT_SV_OFFSET, BootOp, BootPacket,
    block_operand, boot_packets, decode_boot, encode_boot, swap_words)
from spinn_emu.protocol.errors import ProtocolError
from spinn_emu.protocol.structs import Sv

NOW = 0x11223344


def _rig_boot():
    if not hasattr(inspect, "getargspec"):
        inspect.getargspec = lambda f: tuple(inspect.getfullargspec(f))[:4]
    if not hasattr(collections, "Iterable"):
        collections.Iterable = collections.abc.Iterable
    from rig.machine_control import boot
    return boot


class FakeSocket:
    def __init__(self, *a, **kw):
        self.sent = []

    def connect(self, addr):
        pass

    def send(self, data):
        self.sent.append(bytes(data))

    def close(self):
        pass


# --- goldens ---------------------------------------------------------------------

def test_golden_start_packet():
    # version 0001 | opcode 00000001 | op1 0 | op2 0 | op3 = n_blocks - 1 = 29 (BE)
    golden = bytes.fromhex("0001" "00000001" "00000000" "00000000" "0000001d")
    pkt = BootPacket(BootOp.FLOOD_FILL_START, 0, 0, 29)
    assert encode_boot(pkt) == golden
    assert decode_boot(golden) == pkt
    assert SpinnakerBootMessage(SpinnakerBootOpCode.FLOOD_FILL_START, 0, 0, 29).bytestring \
        == golden


def test_golden_data_packet_words_are_byte_swapped():
    # op1 = (256 - 1) << 8 | block 2 = 0x0000ff02; image LE bytes 01 02 03 04 -> BE word
    image = bytes.fromhex("01020304 aabbccdd")
    golden = bytes.fromhex("0001" "00000003" "0000ff02" "00000000" "00000000"
                           "04030201 ddccbbaa")
    pkt = BootPacket(BootOp.FLOOD_FILL_BLOCK, block_operand(2), 0, 0, image)
    assert encode_boot(pkt) == golden
    assert decode_boot(golden) == pkt
    # spinnman's message takes already swapped data
    assert SpinnakerBootMessage(SpinnakerBootOpCode.FLOOD_FILL_BLOCK, 0xFF02, 0, 0,
                                swap_words(image)).bytestring == golden


def test_golden_end_packet():
    golden = bytes.fromhex("0001" "00000005" "00000001" "00000000" "00000000")
    assert encode_boot(BootPacket(BootOp.FLOOD_FILL_CONTROL, 1)) == golden
    assert decode_boot(golden).opcode == BootOp.FLOOD_FILL_CONTROL


def test_swap_words_by_hand():
    assert swap_words(bytes.fromhex("00010203 04050607")) == bytes.fromhex("03020100 07060504")
    assert swap_words(b"") == b""


# --- the real clients' packet sequences --------------------------------------------

def _reassemble(datagrams):
    pkts = [decode_boot(d) for d in datagrams]
    assert pkts[0].opcode == BootOp.FLOOD_FILL_START
    assert pkts[-1] == BootPacket(BootOp.FLOOD_FILL_CONTROL, 1, 0, 0)
    blocks = pkts[1:-1]
    assert len(blocks) == pkts[0].operand3 + 1
    for i, b in enumerate(blocks):
        assert b.opcode == BootOp.FLOOD_FILL_BLOCK
        assert b.operand1 == (255 << 8) | i        # always 255 << 8, even the short last one
    return pkts, b"".join(b.data for b in blocks)


def test_spinnman_boot_sequence(monkeypatch):
    monkeypatch.setattr(sm_boot, "SpiNNManDataView", types.SimpleNamespace(
        get_machine_version=lambda: types.SimpleNamespace(number=3)))
    monkeypatch.setattr(sm_boot.time, "time", lambda: NOW)
    msgs = sm_boot.SpinnakerBootMessages({SystemVariableDefinition.led_0: BOOT_LED0_SPINN3})
    datagrams = [m.bytestring for m in msgs.messages]
    assert len(datagrams) == 32                    # START + 30 DATA + END
    pkts, image = _reassemble(datagrams)
    assert len(image) == 29868
    assert len(pkts[-2].data) == 172 and len(datagrams[-2]) == BOOT_HDR + 172
    sv = Sv.parse(image[BOOT_SV_OFFSET:BOOT_SV_OFFSET + BOOT_SV_LENGTH] + bytes(128))
    assert (sv.hw_ver, sv.led0, sv.unix_time, sv.boot_sig, sv.root_chip) == \
        (3, 0x502, NOW, NOW, 1)
    # our generator makes the same datagrams from the same image
    assert [encode_boot(p) for p in boot_packets(image)] == datagrams


def test_rig_boot_sequence(monkeypatch):
    boot = _rig_boot()
    sock = FakeSocket()
    monkeypatch.setattr(boot.socket, "socket", lambda *a, **kw: sock)
    monkeypatch.setattr(boot.time, "sleep", lambda s: None)
    monkeypatch.setattr(boot.time, "time", lambda: NOW)
    boot.boot("127.0.0.2", **boot.spin3_boot_options)
    assert len(sock.sent) == 29                    # START + 27 DATA + END
    pkts, image = _reassemble(sock.sent)
    assert len(image) == 27168 and len(pkts[-2].data) == 544
    sv = Sv.parse(image[BOOT_SV_OFFSET:BOOT_SV_OFFSET + BOOT_SV_LENGTH] + bytes(128))
    assert (sv.hw_ver, sv.led0, sv.unix_time, sv.boot_sig, sv.root_chip) == \
        (3, 0x502, NOW, NOW, 1)
    assert [encode_boot(p) for p in boot_packets(image)] == sock.sent


# --- the embedded sv (protocols §4.2) ----------------------------------------------

SV_DUMP = bytes.fromhex(            # protocols §4.2, unix_time = boot_sig = 0x11223344
    "00 00 00 00 00 00 00 00 00 00 03 00 04 04 33 00"
    "00 00 00 00 00 00 00 00 00 00 00 00 44 33 22 11"
    "00 00 00 00 c8 00 82 00 3f 00 c8 01 32 00 00 00"
    "02 05 00 00 00 00 00 00 00 00 00 00 00 00 00 00"
    "01 07 14 00 00 00 00 00 00 04 00 00 00 00 00 00"
    "00 40 00 00 00 00 80 00 00 80 00 00 44 33 22 11"
    "00 00 00 00 00 3f 00 00 00 00 00 00 00 00 00 00"
    "00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00")


def test_spinnman_sv_boot_values_match_the_dump():
    v = SystemVariableBootValues()
    for d, val in ((SystemVariableDefinition.hardware_version, 3),
                   (SystemVariableDefinition.unix_timestamp, NOW),
                   (SystemVariableDefinition.boot_signature, NOW),
                   (SystemVariableDefinition.is_root_chip, 1),
                   (SystemVariableDefinition.led_0, BOOT_LED0_SPINN3)):
        v.set_value(d, val)
    assert v.bytestring[:128] == SV_DUMP


@pytest.mark.parametrize("field,offset,fmt,value", [
    ("hw_ver", 0x0A, "B", 3),
    ("p2pb_repeats", 0x0C, "B", 4),
    ("p2p_sql", 0x0D, "B", 4),
    ("clk_div", 0x0E, "B", 0x33),
    ("unix_time", 0x1C, "I", NOW),
    ("cpu_clk", 0x24, "H", 200),
    ("mem_clk", 0x26, "H", 130),
    ("forward", 0x28, "B", 0x3F),
    ("peek_time", 0x2A, "B", 200),
    ("led_period", 0x2B, "B", 1),
    ("netinit_bc_wait", 0x2C, "B", 50),
    ("led0", 0x30, "I", 0x00000502),
    ("root_chip", 0x40, "B", 1),
    ("num_buf", 0x41, "B", 7),
    ("boot_delay", 0x42, "B", 20),
    ("soft_wdog", 0x43, "B", 0),
    ("sysram_heap", 0x48, "I", 1024),
    ("sdram_heap", 0x4C, "I", 0),
    ("iobuf_size", 0x50, "I", 16384),
    ("sdram_bufs", 0x54, "I", 8388608),
    ("sysbuf_size", 0x58, "I", 32768),
    ("boot_sig", 0x5C, "I", NOW),
    ("link_en", 0x65, "B", 0x3F),
])
def test_sv_dump_fields_at_their_offsets(field, offset, fmt, value):
    assert struct.unpack_from("<" + fmt, SV_DUMP, offset)[0] == value
    assert Sv.parse(SV_DUMP + bytes(128))[field] == value


def test_sv_replacement_window():
    assert (BOOT_SV_OFFSET, BOOT_SV_LENGTH) == (384, 128)      # block 0, words 96..127
    assert BOOT_SV_OFFSET + BOOT_SV_LENGTH <= BOOT_BLOCK_BYTES


# --- generator and rejections ----------------------------------------------------

def test_boot_packets_pads_the_last_block():
    pkts = boot_packets(bytes(range(256)) * 4 + b"\x01\x02\x03")    # 1027 bytes
    assert [p.opcode for p in pkts] == [1, 3, 3, 5]
    assert pkts[0].operand3 == 1
    assert pkts[2].data == b"\x01\x02\x03\x00" and pkts[2].operand1 == 0xFF01


def test_boot_packets_rejects_an_image_over_32_blocks():
    boot_packets(bytes(32 * 1024))
    with pytest.raises(ProtocolError, match="33 blocks"):
        boot_packets(bytes(32 * 1024 + 4))


@pytest.mark.parametrize("raw,why", [
    (b"", "shorter"),
    (bytes.fromhex("0001 00000001 00000000 00000000 000000"), "shorter"),
    (bytes.fromhex("0001 00000003 0000ff00 00000000 00000000") + bytes(1028), "exceeds"),
    (bytes.fromhex("0002 00000001 00000000 00000000 00000000"), "version 2"),
    (bytes.fromhex("0001 00000003 0000ff00 00000000 00000000 010203"), "whole number of words"),
])
def test_decode_rejections(raw, why):
    with pytest.raises(ProtocolError, match=why):
        decode_boot(raw)


def test_full_block_is_accepted():
    raw = encode_boot(BootPacket(BootOp.FLOOD_FILL_BLOCK, block_operand(0), 0, 0,
                                 bytes(BOOT_BLOCK_BYTES)))
    assert len(raw) == BOOT_HDR + BOOT_BLOCK_BYTES
    assert decode_boot(raw).data == bytes(BOOT_BLOCK_BYTES)
