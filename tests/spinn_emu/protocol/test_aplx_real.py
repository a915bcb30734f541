"""Real SpiNNaker APLX images are recognised by their build name, never executed
(docs/aplx.md, docs/spynnaker.md)."""
import struct

import pytest

from spinn_emu.core.aplx import EMULATED_BINARIES, ImageError, identify_image
from spinn_emu.protocol.aplx import aplx_extent, build_image, build_name_field, find_build_name

DATE = 0x68EB56E3          # 2025-10-12, the 7.4.1 wheel's build date


def fake_aplx(name, code=2000, date=DATE):
    """An APLX laid out as spinnaker_tools builds one: a record table (copy to ITCM,
    copy to DTCM, zero, exec), the code, then the build info (name, date)."""
    body = bytes(range(256)) * (code // 256) + build_name_field(name) + struct.pack("<I", date)
    body += b"\0" * (-len(body) % 4)
    table = struct.pack("<16I", 2, 0, 64, len(body) - 16, 2, 0x400000, 64 + len(body) - 16, 16,
                        3, 0x400010, 64, 0, 4, 0, 0, 0)
    return table + body


@pytest.mark.parametrize("name", ["IF_curr_exp", "IZK_curr_exp", "neuron_expander",
                                  "reverse_iptag_multicast_source", "synapse_expander"])
def test_emulated_binaries_select_their_kernel(name):
    img = identify_image(fake_aplx(name))
    assert img.binary == name
    assert img.kernel == EMULATED_BINARIES[name]


def test_build_name_is_cut_to_15_characters_and_word_padded():
    assert build_name_field("IF_curr_exp") == b"IF_curr_exp\0"
    assert build_name_field("IZK_curr_exp") == b"IZK_curr_exp\0\0\0\0"
    assert build_name_field("spike_source_poisson") == b"spike_source_po\0"


def test_unknown_real_binary_is_refused_with_its_name():
    with pytest.raises(ImageError, match="'IF_curr_alpha' is not emulated"):
        identify_image(fake_aplx("IF_curr_alpha"))


def test_an_aplx_without_build_name_is_refused():
    raw = struct.pack("<4I", 2, 0, 16, 64) + b"\xff" * 64
    with pytest.raises(ImageError, match="without a build name"):
        identify_image(raw)


def test_stale_tail_of_a_larger_image_is_not_read():
    """spinnman writes each binary over the last at sv->sdram_sys: a shorter image
    must not be taken for the longer one whose tail is still there."""
    small = fake_aplx("IF_curr_alpha", code=512)
    big = fake_aplx("synapse_expander", code=4096)
    mixed = small + big[len(small):]
    assert aplx_extent(mixed) <= len(small)
    assert find_build_name(mixed, known=EMULATED_BINARIES) == "IF_curr_alpha"
    with pytest.raises(ImageError, match="IF_curr_alpha"):
        identify_image(mixed)


def test_a_date_outside_the_plausible_range_is_not_a_build_name():
    assert find_build_name(fake_aplx("IF_curr_exp", date=7)) is None


def test_our_own_descriptor_still_selects_a_kernel():
    assert identify_image(build_image("lif")).kernel == "lif"
    assert identify_image(build_image("lif")).binary is None


def test_garbage_is_refused_with_the_magic():
    with pytest.raises(ImageError, match="magic"):
        identify_image(b"\x99" * 64)


def test_send_buffer_stream_splits_at_stop_and_reports_where_it_ended():
    from spinn_emu.protocol.eieio import (EieioData, EieioType, encode_eieio_data,
                                          split_eieio_stream)
    pkts = [EieioData(EieioType.KEY_32_BIT, (k,), None, None, False, t, True, 0)
            for k, t in ((10, 10), (0x4003, 15), (4, 20))]     # a key that looks like STOP
    raw = b"".join(encode_eieio_data(p) for p in pkts)
    padding, stop = b"\x02\x40", b"\x03\x40"
    ended = []
    got = split_eieio_stream(raw + padding + stop + raw, ended)
    assert [(p.keys, p.payload_prefix) for p in got] == [((10,), 10), ((0x4003,), 15),
                                                          ((4,), 20)]
    assert ended == [True]
    ended = []
    assert len(split_eieio_stream(raw[:-3], ended)) == 2 and ended == [False]
