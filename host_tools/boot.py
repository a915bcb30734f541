"""Host-side boot of a SpiNN-3 (protocols §3.5, §4).

Like spinnman and rig: ask VER once; if nothing answers, send a boot image on
54321, then poll VER until the board reports real coordinates. Our image is a
28 KiB block of zeros carrying the SpiNN-3 system variables at bytes
384..511 (hw_ver 3, led0 0x00000502, the time); a real board would need
SC&MP's image, which we do not ship.
"""
import time

from spinn_emu.consts import BOOT_LED0_SPINN3, ScpCmd
from spinn_emu.protocol.boot import BOOT_SV_LENGTH, BOOT_SV_OFFSET
from spinn_emu.protocol.structs import Sv
from host_tools.transport import ScpConnection, ScpError, send_boot_image

BOOT_IMAGE_BYTES = 28 * 1024
_SV_FIELDS = [sc.name for sc in Sv.subcons if sc.name]


def spinn3_boot_image(now=None):
    """Our boot image: zeros, with the first 128 bytes of an sv (the Sv codec)
    at bytes 384..511 holding spinnman's SpiNN-3 boot values (protocols §4.2)."""
    now = int(time.time()) if now is None else now
    fields = {name: 0 for name in _SV_FIELDS}
    fields.update(hw_ver=3, p2pb_repeats=4, p2p_sql=4, clk_div=0x33, unix_time=now,
                  cpu_clk=200, mem_clk=130, forward=0x3F, peek_time=200, led_period=1,
                  netinit_bc_wait=50, led0=BOOT_LED0_SPINN3, root_chip=1, num_buf=7,
                  boot_delay=20, sysram_heap=1024, iobuf_size=16384, sdram_bufs=8388608,
                  sysbuf_size=32768, boot_sig=now, link_en=0x3F, shm_root=bytes(8),
                  utmp=[0, 0, 0, 0], status_map=bytes(20), p2v_map=bytes(20),
                  v2p_map=bytes(20), ip_addr=bytes(4))
    img = bytearray(BOOT_IMAGE_BYTES)
    img[BOOT_SV_OFFSET:BOOT_SV_OFFSET + BOOT_SV_LENGTH] = Sv.build(fields)[:BOOT_SV_LENGTH]
    return bytes(img)


def version(conn):
    """(x, y, name, version) from CMD_VER to (255,255); raises ScpError."""
    rep = conn.call(255, 255, 0, ScpCmd.CMD_VER, n_args=3)
    x, y = rep.args[0] >> 24, (rep.args[0] >> 16) & 0xFF
    parts = rep.data.rstrip(b"\0").split(b"\0")
    return x, y, parts[0].decode(), parts[1].decode() if len(parts) > 1 else ""


def boot(host, timeout=30.0, progress=print):
    """Boot the board at ``host`` if it is not booted; return its VER answer."""
    with ScpConnection(host, timeout=1.0, retries=1) as conn:
        try:
            x, y, name, ver = version(conn)
            if x != 255:
                return x, y, name, ver
        except ScpError:
            if conn.refused:
                raise ScpError(f"no board at {host}: nothing listens on UDP "
                               f"{conn.sock.getpeername()[1]}") from None
            progress(f"booting {host} ...")
            try:
                send_boot_image(host, spinn3_boot_image())
            except ConnectionRefusedError:
                raise ScpError(f"no board at {host}: nothing listens on the boot port") from None
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                x, y, name, ver = version(conn)
                if x != 255:
                    return x, y, name, ver
            except ScpError:
                if conn.refused:
                    raise ScpError(f"no board at {host}: nothing listens on UDP "
                                   f"{conn.sock.getpeername()[1]}") from None
            time.sleep(0.1)
    raise ScpError(f"board at {host} did not come up within {timeout:.0f} s")
