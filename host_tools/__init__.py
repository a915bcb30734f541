"""spinn_host: the host toolchain. Talks to a board only over UDP."""
