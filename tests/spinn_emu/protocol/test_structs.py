"""Memory-resident structures (protocols §3.4.4, §3.4.6, §3.4.11, §7), checked against
rig's bundled sark.struct and spinnman's struct formats."""
import collections
import collections.abc
import inspect
import struct

import pytest
from spinnman.messages.scp.impl import IPTagGet
from spinnman.model import P2PTable
from spinnman.model.cpu_info import _VCPU_PATTERN, CPUInfo
from spinnman.model.enums import P2PTableRoute

from spinn_emu.consts import IPFLAG_REVERSE, IPFLAG_STRIP, IPFLAG_VALID, P2P_INIT
from spinn_emu.protocol.errors import ProtocolError
from spinn_emu.protocol.scp import ScpReply, encode_reply
from spinn_emu.protocol.sdp import SdpMessage, encode_udp
from spinn_emu.protocol.structs import (
    SV_OFF, VCPU_OFF_APP_ID, VCPU_OFF_APP_NAME, VCPU_OFF_CPU_STATE, VCPU_OFF_IOBUF,
    VCPU_OFF_RT_CODE, VCPU_OFF_SW_VER, VCPU_OFF_TIME, VCPU_OFF_USER0, ChipInfoData, IobufHeader,
    IpTag, RouterEntry, Sv, Vcpu, info_arg1, parse_exact, split_info_arg1)


def _rig():
    if not hasattr(inspect, "getargspec"):
        inspect.getargspec = lambda f: tuple(inspect.getfullargspec(f))[:4]
    if not hasattr(collections, "Iterable"):
        collections.Iterable = collections.abc.Iterable
    import pkg_resources
    from rig.machine_control import consts, struct_file
    with open(pkg_resources.resource_filename("rig", "boot/sark.struct"), "rb") as f:
        return struct_file.read_struct_file(f.read()), consts


def offsets(fmt):
    """{field name: byte offset} of a construct Struct (independent of its build)."""
    out, off = {}, 0
    for sc in fmt.subcons:
        if sc.name:
            out[sc.name] = off
        off += sc.sizeof()
    return out


# --- sizes -----------------------------------------------------------------------

@pytest.mark.parametrize("fmt,size", [(Sv, 256), (Vcpu, 128), (IpTag, 32), (RouterEntry, 16),
                                      (ChipInfoData, 26), (IobufHeader, 16)])
def test_sizes(fmt, size):
    assert fmt.sizeof() == size
    assert len(fmt.build(fmt.parse(bytes(size)))) == size


# --- sv and vcpu against rig's sark.struct -----------------------------------------

# our names (current sark.h) for fields rig's older sark.struct spells differently;
# rig's __PADn words became clock_drift, sync_alignment and sw_ver in SC&MP 4
SV_ALIASES = {b"utmp0": "utmp", b"sys_bufs": "sdram_bufs", b"shm_root.free": "shm_root",
              b"__PAD2": "clock_drift", b"__PAD3": "sync_alignment", b"__PAD4": "sw_ver"}


def test_sv_offsets_match_rig_sark_struct():
    structs, _ = _rig()
    sv = structs[b"sv"]
    assert sv.base == 0xF5007F00 and sv.size == 256
    ours = offsets(Sv)
    matched = 0
    for name, field in sv.fields.items():
        mine = SV_ALIASES.get(name, name.decode())
        if mine in ours:
            assert ours[mine] == field.offset, name
            matched += 1
    assert matched == len(ours) - 1, matched          # all but board_addr (0xbe, newer)
    assert ours["board_addr"] == 0xBE


def test_vcpu_offsets_match_rig_sark_struct():
    structs, _ = _rig()
    vcpu = structs[b"vcpu"]
    assert vcpu.size == 128
    ours = offsets(Vcpu)
    rig = {n.decode(): f.offset for n, f in vcpu.fields.items()}
    for name in ("psr", "sp", "lr", "rt_code", "phys_cpu", "cpu_state", "app_id",
                 "mbox_ap_msg", "mbox_mp_msg", "mbox_ap_cmd", "mbox_mp_cmd", "sw_count",
                 "sw_file", "sw_line", "time", "app_name", "iobuf", "sw_ver"):
        assert ours[name] == rig[name], name
    assert ours["user"] == rig["user0"] == VCPU_OFF_USER0
    assert ours["r"] == rig["r0"] == 0


def test_named_offset_constants():
    ours = offsets(Sv)
    for name, off in SV_OFF.items():
        assert ours[name] == off, name
    v = offsets(Vcpu)
    assert (v["rt_code"], v["cpu_state"], v["app_id"], v["time"], v["app_name"], v["iobuf"],
            v["sw_ver"]) == (VCPU_OFF_RT_CODE, VCPU_OFF_CPU_STATE, VCPU_OFF_APP_ID,
                             VCPU_OFF_TIME, VCPU_OFF_APP_NAME, VCPU_OFF_IOBUF, VCPU_OFF_SW_VER)


@pytest.mark.parametrize("name,off", [
    ("p2p_dims", 0x02), ("hw_ver", 0x0A), ("clock_drift", 0x38), ("sdram_heap", 0x4C),
    ("iobuf_size", 0x50), ("p2v_map", 0x94), ("v2p_map", 0xA8), ("num_cpus", 0xBC),
    ("sdram_sys", 0xC8), ("vcpu_base", 0xCC), ("rtr_copy", 0xD4), ("ip_addr", 0xF0),
    ("sw_ver", 0xFC)])
def test_sv_offsets_spinnman_and_rig_read(name, off):
    # protocols §7.1: the offsets the clients read directly
    assert offsets(Sv)[name] == off


def test_sv_p2p_dims_byte_order():
    # byte 02 = height, byte 03 = width (spinnman reads 0xF5007F02 as y_size, x_size)
    raw = bytearray(256)
    raw[2], raw[3] = 2, 3
    assert Sv.parse(bytes(raw)).p2p_dims == (3 << 8) | 2


def test_vcpu_parsed_by_spinnman():
    fields = dict(Vcpu.parse(bytes(128)))
    fields.update(cpu_state=7, app_id=17, phys_cpu=3, time=12345, iobuf=0x60300000,
                  sw_ver=0x040000, app_name=b"lif".ljust(16, b"\0"), user=[1, 2, 3, 4],
                  rt_code=0, r=list(range(8)))
    raw = Vcpu.build(fields)
    # as spinnman's GetCPUInfoProcess does it
    info = CPUInfo(1, 0, 3, _VCPU_PATTERN.unpack_from(raw, 0))
    assert (info.state.value, info.application_id, info.physical_cpu_id, info.time) == \
        (7, 17, 3, 12345)
    assert (info.iobuf_address, info.software_version) == (0x60300000, 0x040000)
    assert info.application_name == "lif" and list(info.user) == [1, 2, 3, 4]
    assert list(info.registers) == list(range(8))
    assert _VCPU_PATTERN.size == 128


# --- iptag_t against spinnman's '<4s6s3HIH3B' ---------------------------------------

def test_iptag_layout_against_spinnman_pattern():
    # ip, mac, tx_port, timeout, flags, count, rx_port, dest y, dest x, dest port/cpu
    flags = IPFLAG_VALID | IPFLAG_REVERSE | IPFLAG_STRIP
    ref = struct.pack("<4s6s3HIH3B", bytes([127, 0, 0, 1]), b"\x01\x02\x03\x04\x05\x06",
                      17895, 9, flags, 42, 12345, 0x00, 0x01, (1 << 5) | 3) + bytes(7)
    ours = IpTag.build(dict(ip=bytes([127, 0, 0, 1]), mac=b"\x01\x02\x03\x04\x05\x06",
                            tx_port=17895, timeout=9, flags=flags, count=42, rx_port=12345,
                            dest_addr=(0x01 << 8) | 0x00, dest_port=(1 << 5) | 3))
    assert ours == ref
    assert IpTag.parse(ref).dest_addr == 0x0100


def test_iptag_get_reply_parsed_by_spinnman():
    entry = IpTag.build(dict(ip=bytes([10, 0, 0, 9]), mac=bytes(6), tx_port=17895, timeout=0,
                             flags=IPFLAG_VALID | IPFLAG_STRIP, count=0, rx_port=0,
                             dest_addr=0, dest_port=0))
    reply = encode_udp(SdpMessage(0x07, 8, 0xFF, 0, 0, 0, 0, 0,
                                  encode_reply(ScpReply(0x80, 0, (), entry))))
    req = IPTagGet(0, 0, 1)
    resp = req.get_scp_response()
    resp.read_bytestring(reply, 2)
    assert (bytes(resp.ip_address), resp.port, resp.flags, resp.in_use, resp.is_reverse,
            resp.strip_sdp) == (bytes([10, 0, 0, 9]), 17895, 0x8100, True, False, True)


# --- router entries, CMD_INFO data -------------------------------------------------

def test_router_entry_against_rig_and_spinnman():
    _, consts = _rig()
    ref = struct.pack(consts.RTE_PACK_STRING, 3, 0x0311, 0x00000041, 0x00120000, 0xFFFF0000)
    assert RouterEntry.build(dict(next=3, free=0x0311, route=0x41, key=0x00120000,
                                  mask=0xFFFF0000)) == ref
    # spinnman get_routes reads '<2xBxIII': app_id = low byte of `free`
    assert struct.unpack("<2xBxIII", ref) == (0x11, 0x41, 0x00120000, 0xFFFF0000)
    # spinnman load_routes writes '<H2xIII' (next, route, key, mask)
    e = RouterEntry.parse(struct.pack("<H2xIII", 7, 1 << 6, 5, 0xFFFFFFFF))
    assert (e.next, e.free, e.route, e.key, e.mask) == (7, 0, 64, 5, 0xFFFFFFFF)


def test_chip_info_data_against_rig():
    # rig unpacks "<18BHI" from the reply data (states, eth addr, ip); spinnman adds the
    # parent link u16
    states = bytes([7] + [15] * 17)
    raw = ChipInfoData.build(dict(cpu_state=states, eth_addr=0x0000,
                                  ip_addr=bytes([127, 0, 0, 2]), parent_link=7))
    got = struct.unpack_from("<18BHI", raw)
    assert bytes(got[:18]) == states and got[18] == 0
    assert got[19].to_bytes(4, "little") == bytes([127, 0, 0, 2])
    assert struct.unpack_from("<H", raw, 24)[0] == 7


def test_info_arg1_layout():
    # cores 4:0 | links 13:8 | largest router block 24:14 | Ethernet up 25
    assert info_arg1(18, 0x27, 1023, True) == 18 | 0x27 << 8 | 1023 << 14 | 1 << 25
    assert split_info_arg1(info_arg1(18, 0x3C, 1023, False)) == (18, 0x3C, 1023, 0)


# --- the P2P table column words (protocols §7.3) ----------------------------------

P2P_E, P2P_NE, P2P_N, P2P_NONE, P2P_SELF = 0, 1, 2, 6, 7


def column_word(routes):
    """3 bits per destination y (entry y%8 of word y//8); others 'none' (6)."""
    word = P2P_INIT
    for y, r in routes.items():
        word = (word & ~(7 << (3 * y))) | (r << (3 * y))
    return word


def test_p2p_column_goldens():
    # from (0,0): (0,0) self, (0,1) north, (1,0) east, (1,1) north-east
    assert P2P_INIT == 0x00DB6DB6 == column_word({})
    assert column_word({0: P2P_SELF, 1: P2P_N}) == 0x00DB6D97
    assert column_word({0: P2P_E, 1: P2P_NE}) == 0x00DB6D88


def test_p2p_columns_parsed_by_spinnman():
    cols = [struct.pack("<I", 0x00DB6D97), struct.pack("<I", 0x00DB6D88)]
    t = P2PTable(2, 2, [(c, 0) for c in cols])
    assert t.get_route(0, 0) == P2PTableRoute.MONITOR
    assert t.get_route(0, 1) == P2PTableRoute.NORTH
    assert t.get_route(1, 0) == P2PTableRoute.EAST
    assert t.get_route(1, 1) == P2PTableRoute.NORTH_EAST
    assert sorted(t.iterchips()) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    # spinnman reads ceil(h/8)*4 bytes per column at x * 128 from 0xE1010000
    assert P2PTable.get_n_column_bytes(2) == 4 and P2PTable.get_column_offset(1) == 128


def test_p2p_columns_as_rig_reads_them():
    _, consts = _rig()
    for x, word in ((0, 0x00DB6D97), (1, 0x00DB6D88)):
        for y in range(8):
            e = consts.P2PTableEntry((word >> (3 * (y % 8))) & 0b111)
            if y < 2:
                assert e != consts.P2PTableEntry.none
            else:
                assert e == consts.P2PTableEntry.none
    assert consts.P2PTableEntry((0x00DB6D97 >> 0) & 7) == consts.P2PTableEntry.monitor


# --- parse_exact ----------------------------------------------------------------

@pytest.mark.parametrize("n", [0, 31, 33])
def test_parse_exact_rejects_wrong_length(n):
    with pytest.raises(ProtocolError, match="must be 32 bytes"):
        parse_exact(IpTag, bytes(n), "iptag_t")


def test_parse_exact_accepts_exact_length():
    assert parse_exact(RouterEntry, bytes(16), "entry").mask == 0
