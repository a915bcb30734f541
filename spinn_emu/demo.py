"""``make demo``: start an emulated SpiNN-3, drive it as a host would, summarise.

Today this boots the board over UDP, discovers it, loads the ``idle`` kernel
on cores of every chip, runs it and stops it. The thesis LSM in closed loop
replaces the middle part as host_tools and lsm_app arrive.
"""
import sys
import time

from spinn_emu.consts import CpuState, Signal
from host_tools import controller as ctl
from host_tools.board import private_emulator
from host_tools.boot import boot
from host_tools.machine import discover
from host_tools.transport import ScpConnection


def say(text):
    print(f"demo: {text}", flush=True)


def main():
    from spinn_emu.core.aplx import build_image
    t_start = time.monotonic()
    with private_emulator(progress=say) as host:
        x, y, name, ver = boot(host, progress=say)
        say(f"booted: {name} {ver}, boot chip ({x},{y})")
        with ScpConnection(host) as conn:
            chips = discover(conn)
            n_cores = sum(c.n_cores for c in chips.values())
            say(f"discovered {len(chips)} chips, {n_cores} cores, "
                f"{min(c.largest_sdram_block for c in chips.values())} bytes of SDRAM per chip")
            app_id = 30
            targets = {c: range(1, 5) for c in chips}
            ctl.load_application(conn, targets, build_image("idle"), app_id, wait=True)
            n = sum(len(v) for v in targets.values())
            ctl.wait_for_state(conn, app_id, CpuState.CPU_STATE_WAIT, n)
            ctl.send_signal(conn, Signal.SIG_START, app_id)
            ctl.wait_for_state(conn, app_id, CpuState.CPU_STATE_SYNC0, n)
            ctl.send_signal(conn, Signal.SIG_SYNC0, app_id)
            ctl.wait_for_state(conn, app_id, CpuState.CPU_STATE_RUN, n)
            time.sleep(0.5)
            ticks = conn.read_word(1, 1, 0xE5007000 + 128 * 1 + 116)
            say(f"{n} idle cores running on {len(chips)} chips; core (1,1,1) counted {ticks} ticks")
            ctl.stop_application(conn, app_id)
            time.sleep(0.1)
            idle = ctl.count_state(conn, 0, CpuState.CPU_STATE_IDLE)
            say(f"application stopped; {idle} application cores idle again")
    say(f"done in {time.monotonic() - t_start:.1f} s (the LSM closed loop is still to come)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
