"""CMD_IPTAG reply words (protocols §3.4.4; scamp-cmd.c cmd_iptag)."""
import struct

CMD_IPTAG = 26
RC_OK, RC_ARG = 0x80, 0x84
NEW, SET, GET, CLR, TTO = range(5)
IPTAG_T = "<4s6s3HIH3B"                  # spinnman's unpacking of iptag_t (+ pad)


def a1(op, tag=0, flags=0, timeout=0, dest=0):
    return (flags << 28) | (timeout << 24) | (op << 16) | (dest << 8) | tag


def get(scp, tag, n=1):
    r = scp.call(CMD_IPTAG, a1(GET, tag), n)
    assert r.rc == RC_OK
    assert r.payload_len == 32 * n
    return [struct.unpack_from(IPTAG_T, r.raw, 4 + 32 * i) for i in range(n)]


def test_tto_reply_word(scp):
    r = scp.call(CMD_IPTAG, a1(TTO), 9, n_args=1)               # spinnman's IPTagSetTTO
    assert (r.rc, r.payload_len) == (RC_OK, 4)
    assert r.arg1 == (8 << 24) | (8 << 16) | (32 << 8) | 9      # default tto is 9
    tto, size, pool, fixed = struct.unpack_from("<4B", r.raw, 4)
    assert (tto, size, pool, fixed) == (9, 32, 8, 8)


def test_tto_reports_the_previous_value_and_ge_16_only_queries(scp):
    assert scp.call(CMD_IPTAG, a1(TTO), 5, n_args=1).arg1 & 0xFF == 9
    assert scp.call(CMD_IPTAG, a1(TTO), 255, n_args=1).arg1 & 0xFF == 5
    assert scp.call(CMD_IPTAG, a1(TTO), 16, n_args=1).arg1 & 0xFF == 5
    assert scp.call(CMD_IPTAG, a1(TTO), 0, n_args=1).arg1 & 0xFF == 5
    assert scp.call(CMD_IPTAG, a1(TTO), 255, n_args=1).arg1 & 0xFF == 0


def test_get_of_unused_tags(scp):
    tags = get(scp, 0, 8)
    assert len(tags) == 8
    for t in tags:
        flags = t[4]
        assert flags & 0x8000 == 0


def test_get_is_limited_to_256_bytes(scp):
    assert scp.call(CMD_IPTAG, a1(GET, 0), 8).rc == RC_OK
    assert scp.call(CMD_IPTAG, a1(GET, 0), 9).rc == RC_ARG


def test_set_replies_with_the_tag_and_get_shows_it(scp):
    ip = bytes([192, 168, 240, 1])
    r = scp.call(CMD_IPTAG, a1(SET, 3, flags=1), 17895, int.from_bytes(ip, "little"), n_args=1)
    assert (r.rc, r.payload_len, r.arg1) == (RC_OK, 4, 3)       # FEC needs the 18-byte reply
    (t,) = get(scp, 3)
    t_ip, _mac, tx_port, _timeout, flags = t[:5]
    assert t_ip == ip
    assert tx_port == 17895
    assert flags & 0x8000                                       # valid
    assert flags & 0x0100                                       # strip
    assert not flags & 0x0200                                   # not reverse
    r = scp.call(CMD_IPTAG, a1(CLR, 3))
    assert (r.rc, r.payload_len) == (RC_OK, 0)
    (t,) = get(scp, 3)
    assert t[4] & 0x8000 == 0


def test_bad_op_and_tag(scp):
    assert scp.call(CMD_IPTAG, a1(5, 1)).rc == RC_ARG
    assert scp.call(CMD_IPTAG, a1(GET, 16), 1).rc == RC_ARG
    assert scp.call(CMD_IPTAG, a1(SET, 200), 1, 0x0100007F).rc == RC_ARG
