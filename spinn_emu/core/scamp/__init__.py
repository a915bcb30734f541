"""The monitor core (core 0): our SC&MP. One module per command family."""
