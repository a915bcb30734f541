"""SCP requests, replies and arg-word packers (protocols §3), against spinnman and rig."""
import collections
import collections.abc
import inspect
import random
import struct

import pytest
from spinnman.constants import IPTAG_TIME_OUT_WAIT_TIMES
from spinnman.messages.scp.enums import Signal as SmSignal
from spinnman.messages.scp.impl import (
    AppStop, ApplicationRun, CountState, GetChipInfo, GetVersion, IPTagGetInfo, IPTagSet,
    IPTagSetTTO, ReadMemory, ReverseIPTagSet, RouterAlloc, SDRAMAlloc, SendSignal, WriteMemory)
from spinnman.model.enums import CPUState as SmCpuState

from spinn_emu.consts import (
    ALLOC_TAG_RETRY, AllocOp, CpuState, IptagOp, ScpCmd, ScpRc, Signal)
from spinn_emu.protocol.errors import ProtocolError
from spinn_emu.protocol.scp import (
    ScpReply, ScpRequest, alloc_arg1, decode_reply, decode_request, encode_reply,
    encode_request, id_op_mask, iptag_arg1, rtr_arg1, signal_word, split_id_op_mask,
    split_iptag_arg1, split_signal_word)
from spinn_emu.protocol.sdp import SdpMessage, decode_udp, encode_udp
from spinn_emu.protocol.structs import ChipInfoData, info_arg1


def _rig_packets():
    if not hasattr(inspect, "getargspec"):
        inspect.getargspec = lambda f: tuple(inspect.getfullargspec(f))[:4]
    if not hasattr(collections, "Iterable"):
        collections.Iterable = collections.abc.Iterable
    from rig.machine_control import packets
    return packets


def sm_scp_bytes(req, seq=0):
    """spinnman's request bytes after its 8-byte SDP header (no UDP pad)."""
    req.sdp_header.update_for_send(255, 255)
    req.scp_request_header.sequence = seq
    return req.bytestring[8:]


def reply_datagram(rep, srce_x=0, srce_y=0):
    """Wrap an SCP reply the way SCAMP sends it back (flags 0x07, dest 0xFF)."""
    return encode_udp(SdpMessage(0x07, 8, 0xFF, 0x00, 0, 0, srce_x, srce_y, encode_reply(rep)))


def sm_parse_reply(request, datagram):
    resp = request.get_scp_response()
    resp.read_bytestring(datagram, 2)           # spinnman skips the 2 pad bytes
    return resp


# --- goldens ---------------------------------------------------------------------

def test_golden_read_request():
    # READ sv.p2p_dims: cmd 0002 | seq 0007 | addr 0xF5007F02 | len 2 | type 1 (half-word)
    golden = bytes.fromhex("0200 0700" "027f00f5" "02000000" "01000000")
    req = ScpRequest(ScpCmd.CMD_READ, 7, 0xF5007F02, 2, 1)
    assert encode_request(req) == golden
    assert decode_request(golden) == req
    assert sm_scp_bytes(ReadMemory((0, 0, 0), 0xF5007F02, 2), 7) == golden


def test_golden_bare_ok_reply_is_14_bytes():
    rep = ScpReply(ScpRc.RC_OK, 0x1234)
    assert encode_reply(rep) == bytes.fromhex("8000 3412")
    assert len(reply_datagram(rep)) == 14


def test_golden_iptag_set_reply():
    # protocols §5.6: rc 0x80, seq 0, arg1 = tag 1
    data = bytes.fromhex("8000 0000 01000000")
    assert encode_reply(ScpReply(ScpRc.RC_OK, 0, (1,))) == data
    assert decode_reply(data, 1) == ScpReply(0x80, 0, (1,))
    # a READ reply's data starts right after seq
    assert decode_reply(bytes.fromhex("8000 0500 0202"), 0).data == b"\x02\x02"


# --- spinnman requests: our arg packers reproduce its words -------------------

def test_matches_spinnman_requests():
    cases = [
        (WriteMemory((1, 1, 0), 0x60240000, b"\x01\x02\x03\x04"),
         ScpRequest(ScpCmd.CMD_WRITE, 0, 0x60240000, 4, 2, b"\x01\x02\x03\x04")),
        (IPTagSet(0, 0, [0, 0, 0, 0], 0, 1, strip=True, use_sender=True),
         ScpRequest(ScpCmd.CMD_IPTAG, 0, iptag_arg1(IptagOp.IPTAG_SET, 1, flags=0b0101), 0, 0)),
        (IPTagSet(0, 0, [192, 168, 1, 2], 17895, 3, strip=True),
         ScpRequest(ScpCmd.CMD_IPTAG, 0, iptag_arg1(IptagOp.IPTAG_SET, 3, flags=0b0001), 17895,
                    0x0201A8C0)),
        (ReverseIPTagSet(0, 0, 1, 0, 3, 12345, 2, 1),   # dest (1,0,3), rx 12345, tag 2, sdp port 1
         ScpRequest(ScpCmd.CMD_IPTAG, 0, iptag_arg1(IptagOp.IPTAG_SET, 2, flags=0b0011,
                                                    dest_port_cpu=(1 << 5) | 3),
                    1 << 24 | 0 << 16 | 12345, 0)),
        (IPTagSetTTO(255, 255, IPTAG_TIME_OUT_WAIT_TIMES.TIMEOUT_2560_ms),
         ScpRequest(ScpCmd.CMD_IPTAG, 0, iptag_arg1(IptagOp.IPTAG_TTO, 0), 9, 0)),
        (IPTagGetInfo(255, 255),
         ScpRequest(ScpCmd.CMD_IPTAG, 0, iptag_arg1(IptagOp.IPTAG_TTO, 0), 255, 0)),
        (AppStop(17),
         ScpRequest(ScpCmd.CMD_NNP, 0, 0x003F0000,
                    5 << 28 | signal_word(Signal.SIG_STOP, 0xFF, 17), 0x80003F00)),
        (SendSignal(17, SmSignal.SYNC0),
         ScpRequest(ScpCmd.CMD_SIG, 0, 0, signal_word(Signal.SIG_SYNC0, 0xFF, 17), 0xFFFF)),
        (ApplicationRun(17, 1, 0, [1, 2, 17], wait=True),
         ScpRequest(ScpCmd.CMD_AR, 0, id_op_mask(17, 1, 0b100000000000000110), 0, 0)),
        (SDRAMAlloc(0, 0, 17, 1000, tag=201),
         ScpRequest(ScpCmd.CMD_ALLOC, 0, alloc_arg1(AllocOp.ALLOC_SDRAM, 17, ALLOC_TAG_RETRY),
                    1000, 201)),
        (RouterAlloc(0, 0, 17, 12),
         ScpRequest(ScpCmd.CMD_ALLOC, 0, alloc_arg1(AllocOp.ALLOC_RTR, 17), 12, 0)),
        (CountState(0, 0, 17, SmCpuState.READY),
         ScpRequest(ScpCmd.CMD_COUNT, 0, 17, CpuState.CPU_STATE_WAIT, 0)),
        (GetChipInfo(0, 0), ScpRequest(ScpCmd.CMD_INFO, 0, 0x5F, 0, 0)),
        (GetVersion(0, 0, 0), ScpRequest(ScpCmd.CMD_VER, 0, 0, 0, 0)),
    ]
    for theirs, ours in cases:
        raw = sm_scp_bytes(theirs)
        assert raw == encode_request(ours), type(theirs).__name__
        assert decode_request(raw) == ours


def test_iptag_arg1_split_of_spinnman_use_sender_strip():
    # FEC handshake arg1 = 1 << 30 (use sender) | 1 << 28 (strip) | 1 << 16 | tag
    word = 1 << 30 | 1 << 28 | 1 << 16 | 1
    assert split_iptag_arg1(word) == (0b0101, 0, IptagOp.IPTAG_SET, 0, 1)
    assert iptag_arg1(IptagOp.IPTAG_SET, 1, flags=0b0101) == word


def test_word_packers_by_hand():
    assert id_op_mask(17, 1, 0x6) == 0x11040006
    assert split_id_op_mask(0x11040006) == (17, 1, 6)
    assert signal_word(4, 0xFF, 17) == 0x0004FF11
    assert split_signal_word(0x0004FF11) == (4, 0xFF, 17)
    assert alloc_arg1(0, 17, 4) == 0x00041100
    assert rtr_arg1(2, 17, 12) == 0x000C1102


# --- replies parsed by spinnman and rig -------------------------------------------

def test_version_reply_parsed_by_spinnman():
    # arg1 = p2p_addr << 16 | phys << 8 | virt; arg2 = 0xFFFF << 16 | 256; arg3 = build date
    rep = ScpReply(ScpRc.RC_OK, 0, (0x0000 << 16 | 0 << 8 | 0, 0xFFFF0000 | 256, 1700000000),
                   b"SC&MP/SpiNNaker\0" b"4.0.0\0")
    info = sm_parse_reply(GetVersion(0, 0, 0), reply_datagram(rep)).version_info
    assert (info.name, info.hardware, info.version_number) == ("SC&MP", "SpiNNaker", (4, 0, 0))
    assert (info.x, info.y, info.p) == (0, 0, 0)
    assert info.version_string == "4.0.0"


def test_tto_reply_parsed_by_spinnman():
    # arg1 = 8 << 24 (fixed) | 8 << 16 (pool) | 32 << 8 (sizeof iptag_t) | old tto
    rep = ScpReply(ScpRc.RC_OK, 0, (8 << 24 | 8 << 16 | 32 << 8 | 9,))
    r = sm_parse_reply(IPTagGetInfo(255, 255), reply_datagram(rep))
    assert (r.transient_timeout, r.pool_size, r.fixed_size) == \
        (IPTAG_TIME_OUT_WAIT_TIMES.TIMEOUT_2560_ms.value, 8, 8)


def test_chip_info_reply_parsed_by_spinnman():
    data = ChipInfoData.build(dict(cpu_state=bytes([7] + [15] * 17), eth_addr=0x0000,
                                   ip_addr=bytes([127, 0, 0, 2]), parent_link=7))
    rep = ScpReply(ScpRc.RC_OK, 0, (info_arg1(18, 0b100111, 1023, True), 123469792, 20000), data)
    r = sm_parse_reply(GetChipInfo(1, 1), reply_datagram(rep, 1, 1))
    s = r.chip_info
    assert (s.x, s.y, s.n_cores, s.working_links, s.n_free_multicast_routing_entries) == \
        (1, 1, 18, [0, 1, 2, 5], 1023)
    assert s.is_ethernet_available and s.ethernet_ip_address == "127.0.0.2"
    assert s.largest_free_sdram_block == 123469792
    assert s.parent_link is None                     # 7 = "self" on the root chip


def test_sdram_alloc_reply_parsed_by_spinnman():
    rep = ScpReply(ScpRc.RC_OK, 3, (0x60240000,))
    r = sm_parse_reply(SDRAMAlloc(0, 0, 17, 1000), reply_datagram(rep))
    assert r.base_address == 0x60240000


def test_rig_scp_packet_round_trip():
    packets = _rig_packets()
    rng = random.Random(4)
    for _ in range(50):
        args = [rng.getrandbits(32) for _ in range(3)]
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(257)))
        theirs = packets.SCPPacket(reply_expected=True, dest_port=0, dest_cpu=0, dest_x=1,
                                   dest_y=0, cmd_rc=ScpCmd.CMD_WRITE, seq=rng.randrange(65536),
                                   arg1=args[0], arg2=args[1], arg3=args[2], data=data)
        ours = ScpRequest(ScpCmd.CMD_WRITE, theirs.seq, *args, data)
        sdp = SdpMessage(0x87, 0xFF, 0, 0xFF, 1, 0, 0, 0, encode_request(ours))
        assert encode_udp(sdp) == theirs.bytestring
        assert decode_request(decode_udp(theirs.bytestring).data) == ours
    # rig parses our replies with n_args as the caller expects
    for n in range(4):
        rep = ScpReply(ScpRc.RC_OK, 9, tuple(range(1, n + 1)), b"xy")
        got = packets.SCPPacket.from_bytestring(reply_datagram(rep), n_args=n)
        assert (got.cmd_rc, got.seq, got.data) == (0x80, 9, b"xy")
        assert [got.arg1, got.arg2, got.arg3][:n] == list(range(1, n + 1))


def test_round_trip_random():
    rng = random.Random(5)
    for _ in range(200):
        req = ScpRequest(rng.randrange(65536), rng.randrange(65536), rng.getrandbits(32),
                         rng.getrandbits(32), rng.getrandbits(32),
                         bytes(rng.randrange(256) for _ in range(rng.randrange(257))))
        assert decode_request(encode_request(req)) == req
        n = rng.randrange(4)
        rep = ScpReply(rng.randrange(65536), rng.randrange(65536),
                       tuple(rng.getrandbits(32) for _ in range(n)), bytes(rng.randrange(10)))
        assert decode_reply(encode_reply(rep), n) == rep


def test_precompiled_words_are_the_construct_definitions():
    """encode/decode go through precompiled structs (both sides of every host poll);
    they must be ScpRequestFormat / ScpReplyFormat to the byte, both ways."""
    from spinn_emu.protocol.scp import ScpReplyFormat, ScpRequestFormat, split_reply_header
    rng = random.Random(11)
    for _ in range(300):
        w = dict(cmd_rc=rng.randrange(65536), seq=rng.randrange(65536),
                 arg1=rng.getrandbits(32), arg2=rng.getrandbits(32), arg3=rng.getrandbits(32),
                 data=bytes(rng.randrange(256) for _ in range(rng.randrange(40))))
        req = ScpRequest(w["cmd_rc"], w["seq"], w["arg1"], w["arg2"], w["arg3"], w["data"])
        raw = ScpRequestFormat.build(w)
        assert encode_request(req) == raw
        assert decode_request(raw) == req
        n = rng.randrange(4)
        args = [rng.getrandbits(32) for _ in range(n)]
        raw = ScpReplyFormat.build(dict(cmd_rc=w["cmd_rc"], seq=w["seq"], args=args,
                                        data=w["data"]), n_args=n)
        rep = ScpReply(w["cmd_rc"], w["seq"], tuple(args), w["data"])
        assert encode_reply(rep) == raw
        assert decode_reply(raw, n) == rep
        assert split_reply_header(raw) == (w["cmd_rc"], w["seq"])


def test_out_of_range_words_are_refused():
    """As the compiled construct formats refused them (struct.error)."""
    with pytest.raises(struct.error):
        encode_request(ScpRequest(1 << 16, 0))
    with pytest.raises(struct.error):
        encode_reply(ScpReply(0x80, -1))
    with pytest.raises(TypeError):
        encode_request(ScpRequest(1, 0, data=5))


def test_args_are_masked_to_u32():
    raw = encode_request(ScpRequest(2, 0, -1, 1 << 32, 0))
    assert struct.unpack_from("<3I", raw, 4) == (0xFFFFFFFF, 0, 0)


# --- rejections ----------------------------------------------------------------

@pytest.mark.parametrize("n", [0, 4, 15])
def test_request_truncated(n):
    with pytest.raises(ProtocolError, match="shorter"):
        decode_request(bytes(n))


def test_request_oversized():
    decode_request(bytes(16 + 256))
    with pytest.raises(ProtocolError, match="exceeds"):
        decode_request(bytes(16 + 257))


def test_reply_shorter_than_its_args():
    with pytest.raises(ProtocolError, match="shorter"):
        decode_reply(bytes(3))
    with pytest.raises(ProtocolError, match="3 args"):
        decode_reply(bytes(15), 3)


def test_reply_with_too_many_args():
    with pytest.raises(ProtocolError, match="at most 3"):
        encode_reply(ScpReply(0x80, 0, (1, 2, 3, 4)))
