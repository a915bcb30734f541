"""Point the unmodified spinnman 1!7.4.1 at a board and describe it.

    .venv/bin/python examples/spinnman_info.py [HOST]      (default 127.0.0.2)

Start a board first (``.venv/bin/spinn_emu boot &``); spinnman boots it over
UDP 54321 if it is not booted yet.  spinnman reads no cfg file here: its
packaged defaults plus ``[Machine] version = 3`` (a SpiNN-3), set in memory.
"""
import sys

from spinn_utilities.config_holder import clear_cfg_files, set_config
from spinnman.config_setup import add_spinnman_cfg
from spinnman.data.spinnman_data_writer import SpiNNManDataWriter
from spinnman.transceiver import create_transceiver_from_hostname

host = sys.argv[1] if len(sys.argv) > 1 else "127.0.0.2"
clear_cfg_files(True)
add_spinnman_cfg()
SpiNNManDataWriter.mock()
set_config("Machine", "version", "3")
tx = create_transceiver_from_hostname(host)
try:
    machine = tx.get_machine_details()
    print(machine)
    for chip in machine.chips:
        print(f"  chip ({chip.x},{chip.y}): {chip.n_processors} cores, {chip.sdram} bytes SDRAM, "
              f"links {sorted(link.source_link_id for link in chip.router.links)}")
finally:
    tx.close()
