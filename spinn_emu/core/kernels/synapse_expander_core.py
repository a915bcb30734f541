"""sPyNNaker 7.4.1's ``synapse_expander.aplx`` as a system application on the board.

sPyNNaker runs it on each population core before the neuron binary, with vcpu
``user0`` at the core's data-spec pointer table and ``user1`` the id of the
CONNECTOR_BUILDER region. It generates the synaptic matrix rows from the
connection-builder region (the algorithm, bit-exact: :mod:`.synapse_expander`)
into the SYNAPTIC_MATRIX region named in the builder's header, then finishes
(cpu_state FINISHED, rt_code 0). A builder with no edges (all projections
generated on the host, e.g. FromListConnector) leaves the matrix as it is.
"""
from __future__ import annotations

import numpy as np

from spinn_emu.core.app_core import KernelError
from spinn_emu.core.tick_kernel import TickKernel
from spinn_emu.memory import MemoryFault

#: builder header words (golden-next/expander README §2): region ids 0-3, n_in_edges 4
N_IN_EDGES_WORD = 4


class SynapseExpander(TickKernel):
    name = "synapse_expander"
    completes = True

    def initialise(self):
        core = self.core
        mem = core.chip.mem
        _, words = self.user1_region()
        table = self.region_table()
        if words.size <= N_IN_EDGES_WORD:
            raise KernelError(f"connection builder region: {words.size} words")
        n_edges = int(words[N_IN_EDGES_WORD])
        if n_edges == 0:
            core.log("synapse_expander: no edges to expand\n")
            return
        matrix_rid = int(words[0])
        if matrix_rid >= len(table) or not table[matrix_rid].used:
            raise KernelError(f"connection builder names matrix region {matrix_rid}, "
                              "which has no pointer")
        from . import synapse_expander as X
        desc = table[matrix_rid]
        n_words = desc.n_words or self.region_gap_words(matrix_rid)
        if not n_words:
            raise KernelError(f"matrix region {matrix_rid} was reserved without a size "
                              "and is the last one")
        try:
            matrix = np.frombuffer(mem.read(desc.pointer, 4 * n_words), "<u4").copy()
            done = X.expand_on_core(words, matrix)
            mem.write(desc.pointer, matrix.astype("<u4").tobytes())
        except (ValueError, MemoryFault) as e:
            raise KernelError(f"synapse_expander: {e}") from None
        core.log(f"synapse_expander: {n_edges} edges expanded ({done})\n")
