"""Host-side boot of a SpiNN-3 (protocols §3.5, §4).

Like spinnman and rig: ask VER once; if nothing answers, send a boot image on
54321, then poll VER until the board reports real coordinates. Our image is a
28 KiB block of zeros carrying the SpiNN-3 system variables at bytes
384..511 (hw_ver 3, led0 0x00000502, the time); a real board would need
SC&MP's image, which we do not ship.
"""
import time

from spinn_emu.consts import BOOT_LED0_SPINN3, ScpCmd
from spinn_emu.protocol.boot import BOOT_SV_OFFSET
from host_tools.transport import ScpConnection, ScpError, send_boot_image

BOOT_IMAGE_BYTES = 28 * 1024


def spinn3_boot_image(now=None):
    now = int(time.time()) if now is None else now
    img = bytearray(BOOT_IMAGE_BYTES)
    sv = bytearray(128)
    sv[0x0A] = 3                                        # hw_ver
    sv[0x0C:0x0E] = b"\x04\x04"                         # p2pb_repeats, p2p_sql
    sv[0x0E] = 0x33                                     # clk_div
    sv[0x1C:0x20] = now.to_bytes(4, "little")           # unix_time
    sv[0x30:0x34] = BOOT_LED0_SPINN3.to_bytes(4, "little")
    img[BOOT_SV_OFFSET:BOOT_SV_OFFSET + 128] = sv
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
            progress(f"booting {host} ...")
            send_boot_image(host, spinn3_boot_image())
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                x, y, name, ver = version(conn)
                if x != 255:
                    return x, y, name, ver
            except ScpError:
                pass
            time.sleep(0.1)
    raise ScpError(f"board at {host} did not come up within {timeout:.0f} s")
