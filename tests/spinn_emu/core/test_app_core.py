"""Application cores on a lone Chip(1,1): loading by CMD_AR / CMD_AS, the state
machine driven by CMD_SIG / CMD_NNP, and RTE with its reason in IOBUF
(protocols §3.4.7, §3.4.9, §3.4.10, §7.2, §7.4, §8.1 item 6)."""
import struct

import pytest

from spinn_emu.core.aplx import build_image
from spinn_emu.core.scamp.dispatch import scp_dispatch
from spinn_emu.protocol.sdp import SdpMessage

CMD_READ, CMD_WRITE, CMD_COUNT, CMD_AR, CMD_NNP, CMD_SIG, CMD_AS, CMD_ALLOC, CMD_INFO = (
    2, 3, 15, 19, 20, 22, 24, 28, 31)
RC_OK, RC_ARG, RC_P2P_NOREPLY = 0x80, 0x84, 0x8B
RTE, INIT, WAIT, RUN, SYNC0, PAUSE, EXIT, IDLE = 2, 4, 5, 7, 8, 10, 11, 15
SIG_STOP, SIG_START, SIG_SYNC0, SIG_PAUSE, SIG_CONT, SIG_EXIT = 2, 3, 4, 6, 7, 8
RTE_SWERR = 13                                    # sark.h rte_code_e

SDRAM_SYS = 0x67800000
VCPU = 0xE5007000
APP = 30


class Host:
    def __init__(self, chip):
        self.chip = chip
        self.out = []
        chip.route_sdp = self.out.append

    def call(self, cmd, arg1=0, arg2=0, arg3=0, data=b""):
        self.out.clear()
        raw = struct.pack("<HHIII", cmd, 77, arg1, arg2, arg3) + data
        scp_dispatch(self.chip, SdpMessage(0x87, 0xFF, 0, 0xFF, 1, 1, 0, 0, raw))
        self.chip.run_due()          # one turn of the chip's loop: deferred start-up runs
        (rep,) = self.out
        rc, seq = struct.unpack_from("<HH", rep.data)
        assert seq == 77
        return rc, rep.data[4:]

    def ok(self, *a, **kw):
        rc, payload = self.call(*a, **kw)
        assert rc == RC_OK
        return payload

    def write(self, addr, data):
        for off in range(0, len(data), 256):
            chunk = data[off:off + 256]
            self.ok(CMD_WRITE, addr + off, len(chunk), 0, data=chunk)

    def read(self, addr, n):
        out = b""
        while n:
            k = min(n, 256)
            out += self.ok(CMD_READ, addr, k, 0)
            addr, n = addr + k, n - k
        return out

    def states(self):
        payload = self.ok(CMD_INFO)
        return list(payload[12:30])

    def signal(self, sig, app_id=APP):
        """CMD_SIG type 2 (NN), what rig uses for START/EXIT and any chip accepts."""
        self.ok(CMD_SIG, 2, (sig << 16) | (0xFF << 8) | app_id, 0xFFFF)


def id_op_mask(app_id, wait, cores):
    mask = 0
    for p in cores:
        mask |= 1 << p
    return (app_id << 24) | (int(wait) << 18) | mask


def vcpu(host, p):
    raw = host.read(VCPU + 128 * p, 128)
    return dict(rt_code=raw[44], cpu_state=raw[46], app_id=raw[47],
                app_name=raw[72:88].rstrip(b"\0"), iobuf=struct.unpack_from("<I", raw, 88)[0],
                user1=struct.unpack_from("<I", raw, 116)[0])


def iobuf_text(chip, p):
    ptr = chip.mem.read_word(VCPU + 128 * p + 88)
    assert ptr, "no IOBUF"
    nxt, _time, _ms, used = struct.unpack("<4I", chip.mem.read(ptr, 16))
    assert nxt == 0
    assert 0 < used <= chip.mem.read_word(0xF5007F00 + 0x50)     # sv->iobuf_size
    return chip.mem.read(ptr + 16, used).decode()


@pytest.fixture
def host(chip):
    return Host(chip)


@pytest.fixture
def idle_at_sys(host):
    img = build_image("idle")
    assert len(img) == 32
    host.write(SDRAM_SYS, img)
    return img


def test_load_without_wait_goes_to_sync0(host, idle_at_sys):
    assert host.ok(CMD_AR, id_op_mask(APP, False, [1, 2])) == b""
    st = host.states()
    assert st[0] == RUN
    assert st[1] == st[2] == SYNC0
    assert st[3:] == [IDLE] * 15
    v = vcpu(host, 1)
    assert (v["app_id"], v["app_name"], v["rt_code"]) == (APP, b"idle", 0)
    assert vcpu(host, 3)["app_id"] == 0


def test_load_with_wait_then_start(host, idle_at_sys):
    host.ok(CMD_AR, id_op_mask(APP, True, [4, 5, 6]))
    assert host.states()[4:7] == [WAIT] * 3
    host.signal(SIG_START, app_id=APP + 1)              # another application: no effect
    assert host.states()[4:7] == [WAIT] * 3
    host.signal(SIG_START)
    assert host.states()[4:7] == [SYNC0] * 3


def test_state_machine_through_sync0_pause_cont_stop(host, chip, idle_at_sys):
    host.ok(CMD_AR, id_op_mask(APP, True, [1, 2]))
    host.signal(SIG_SYNC0)                               # not yet: still waiting for START
    host.signal(SIG_CONT)
    assert host.states()[1:3] == [WAIT, WAIT]
    host.signal(SIG_START)
    host.signal(SIG_PAUSE)                               # not running yet: ignored
    host.signal(SIG_START)
    assert host.states()[1:3] == [SYNC0, SYNC0]
    host.signal(SIG_SYNC0)
    assert host.states()[1:3] == [RUN, RUN]
    before = vcpu(host, 1)["user1"]
    for _ in range(5):
        chip._tick_cores()                               # the 1 kHz timer
    # idle counts ticks in user1 (the chip's own timer may have added some too)
    assert vcpu(host, 1)["user1"] >= before + 5
    host.signal(SIG_PAUSE)
    assert host.states()[1:3] == [PAUSE, PAUSE]
    paused = vcpu(host, 1)["user1"]
    chip._tick_cores()
    assert vcpu(host, 1)["user1"] == paused              # paused: no ticks
    host.signal(SIG_CONT)
    assert host.states()[1:3] == [RUN, RUN]
    host.signal(SIG_CONT)
    host.signal(SIG_START)
    assert host.states()[1:3] == [RUN, RUN]
    host.signal(SIG_STOP)
    assert host.states()[1:3] == [IDLE, IDLE]
    assert vcpu(host, 1)["app_id"] == 0


def test_exit(host, idle_at_sys):
    host.ok(CMD_AR, id_op_mask(APP, False, [7]))
    host.signal(SIG_SYNC0)
    assert host.states()[7] == RUN
    host.signal(SIG_EXIT)
    assert host.states()[7] == EXIT


def test_spinnman_app_stop_frees_the_app_and_idles_its_cores(host, chip, idle_at_sys):
    host.ok(CMD_AR, id_op_mask(APP, False, [1, 2, 3]))
    host.ok(CMD_AR, id_op_mask(APP + 1, False, [4]))
    ptr = struct.unpack("<I", host.ok(CMD_ALLOC, (APP << 8) | 0, 4096, 0))[0]
    assert ptr
    entry = struct.unpack("<I", host.ok(CMD_ALLOC, (APP << 8) | 3, 8))[0]
    assert entry
    chip.mc.set(entry, 0x1000, 0xFFFFF000, 1 << 7, APP)
    # spinnman AppStop: CMD_NNP SIG0 op 5 (signal app) with STOP (protocols §3.4.9)
    host.ok(CMD_NNP, 0x003F0000, (5 << 28) | (SIG_STOP << 16) | (0xFF << 8) | APP, 0x80003F00)
    st = host.states()
    assert st[1:4] == [IDLE] * 3
    assert st[4] == SYNC0                                 # other application untouched
    free_bytes, largest = struct.unpack("<II", host.ok(CMD_ALLOC, 6))
    assert largest == 123_469_792                         # the app's SDRAM went back
    info_a1 = struct.unpack_from("<I", host.ok(CMD_INFO))[0]
    assert (info_a1 >> 14) & 0x7FF == 1023                # and its router entries,
    assert chip.mc.key[entry] == 0xFFFFFFFF               # cleared


def test_count_on_a_lone_chip_is_partial(host, idle_at_sys):
    host.ok(CMD_AR, id_op_mask(APP, True, [1, 2]))
    rc, payload = host.call(CMD_COUNT, APP, WAIT)
    # the other three chips of the board cannot answer (protocols §3.4.8)
    assert rc == RC_P2P_NOREPLY
    assert struct.unpack_from("<I", payload)[0] == 2


def test_mc_signal_is_refused_off_the_root_chip(host, idle_at_sys):
    host.ok(CMD_AR, id_op_mask(APP, False, [1]))
    rc, _ = host.call(CMD_SIG, 0, (SIG_SYNC0 << 16) | 0xFF00 | APP, 0xFFFF)
    assert rc == RC_ARG
    assert host.states()[1] == SYNC0


def test_ar_refuses_the_monitor(host, idle_at_sys):
    rc, payload = host.call(CMD_AR, id_op_mask(APP, False, [0, 1]))
    assert (rc, payload) == (RC_ARG, b"")
    assert host.states()[1] == IDLE


def test_as_loads_from_any_address(host):
    host.write(0x60800000, build_image("idle"))
    host.ok(CMD_AS, 0x60800000, id_op_mask(APP, True, [9]))
    assert host.states()[9] == WAIT


@pytest.mark.parametrize("image, why", [
    (b"\x7fELF" + bytes(28), "image"),                       # not our descriptor
    (bytes(32), "image"),                                    # nothing written there
    (build_image("idle")[:16] + b"nosuchkernel".ljust(16, b"\0"), "nosuchkernel"),
    (build_image("idle")[:8] + struct.pack("<I", 99) + build_image("idle")[12:], "99"),
])
def test_garbage_image_goes_to_rte_with_a_reason(host, chip, image, why):
    host.write(SDRAM_SYS, image)
    host.ok(CMD_AR, id_op_mask(APP, False, [3]))
    v = vcpu(host, 3)
    assert v["cpu_state"] == RTE
    assert v["rt_code"] == RTE_SWERR
    assert host.states()[3] == RTE
    text = iobuf_text(chip, 3)
    assert "RTE" in text
    assert why in text
    # spinnman's get_iobuf reads the same through SCP (sv + 0x50, vcpu + 88)
    assert v["iobuf"] == chip.mem.read_word(VCPU + 128 * 3 + 88)


def _real_aplx(name):
    """A real APLX's shape (docs/aplx.md): record table, code, build name, build date."""
    from spinn_emu.protocol.aplx import build_name_field
    body = bytes(range(256)) * 4 + build_name_field(name) + struct.pack("<I", 0x68EB56E3)
    table = struct.pack("<16I", 2, 0, 64, len(body), 4, 0, 0, 0, *([0] * 8))
    return table + body


def test_an_unknown_real_binary_goes_to_rte_with_its_name(host, chip):
    host.write(SDRAM_SYS, _real_aplx("IF_curr_alpha"))
    host.ok(CMD_AR, id_op_mask(APP, True, [3]))
    assert host.states()[3] == RTE
    text = iobuf_text(chip, 3)
    assert "'IF_curr_alpha' is not emulated" in text and "nothing is executed" in text


def test_a_real_binary_the_board_emulates_is_loaded_by_its_name(host, chip):
    host.write(SDRAM_SYS, _real_aplx("IF_curr_exp"))
    host.ok(CMD_AR, id_op_mask(APP, True, [3]))
    assert host.states()[3] == WAIT
    assert chip.mem.read(VCPU + 128 * 3 + 72, 16).rstrip(b"\0") == b"IF_curr_exp"
    assert "emulated by kernel 'lif'" in iobuf_text(chip, 3)


def test_a_core_in_rte_can_be_loaded_again(host, idle_at_sys):
    host.write(SDRAM_SYS, bytes(32))
    host.ok(CMD_AR, id_op_mask(APP, False, [2]))
    assert host.states()[2] == RTE
    host.write(SDRAM_SYS, build_image("idle"))
    host.ok(CMD_AR, id_op_mask(APP, True, [2]))
    assert host.states()[2] == WAIT
