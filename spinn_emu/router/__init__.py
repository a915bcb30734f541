"""A chip's router: MC table and allocator, P2P table, diagnostic registers."""
