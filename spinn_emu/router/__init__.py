"""A chip's router: MC table and allocator, P2P table, diagnostic registers."""
from spinn_emu.numba_cache import use_source_cache

use_source_cache()
