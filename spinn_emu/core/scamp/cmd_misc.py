"""CMD_LED, CMD_SYNC, CMD_REMAP (scamp-cmd.c)."""
from spinn_emu.consts import NUM_CPUS, CpuState, ScpRc
from spinn_emu.core.scamp.dispatch import err, ok


def cmd_led(chip, req, ctx):
    """arg1: 2 bits per LED (1 toggle, 2 off, 3 on). We keep the LED word only."""
    chip.leds = req.arg1
    return ok()


def cmd_sync(chip, req, ctx):
    """arg1 = 1/0: enable/disable the sync beacon (recorded, no effect here)."""
    chip.sync_beacon = bool(req.arg1)
    return ok()


def cmd_remap(chip, req, ctx):
    """arg1 = core (arg2 bit 0: physical). The core is taken out of service
    (DEAD); the monitor cannot be remapped."""
    core = req.arg1
    if not 1 <= core < NUM_CPUS:
        return err(ScpRc.RC_ARG)
    chip.cores[core].stop_kernel()
    chip.set_cpu_state(core, CpuState.CPU_STATE_DEAD)
    return ok()
