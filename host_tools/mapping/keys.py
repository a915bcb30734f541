"""Keys: a routing key and mask per slice.

``allocate_keys(slices) -> {slice index: (base key, mask, colour bits)}``.
Slice ``s`` owns the block ``(s + 1) << KEY_SHIFT`` with mask ``KEY_MASK``; a
neuron slice's neuron ``i`` sends ``base | i << COLOUR_BITS | colour`` (sPyNNaker's
colour bits, chip-and-kernels §3.8: the low bits count ticks so a late packet is
recognised), an injector's id ``i`` sends ``base + i`` (no colour). Block 0 is left
unused (key 0 is what an unset register holds).
"""
KEY_SHIFT = 12
KEY_MASK = (0xFFFFFFFF << KEY_SHIFT) & 0xFFFFFFFF
COLOUR_BITS = 4


def allocate_keys(slices):
    out = {}
    for s in slices:
        if s.index + 1 >= 1 << (32 - KEY_SHIFT):
            raise ValueError("more slices than the key space holds")
        colour = 0 if s.pop.model == "injector" else COLOUR_BITS
        out[s.index] = ((s.index + 1) << KEY_SHIFT, KEY_MASK, colour)
    return out


def neuron_key(base, i, colour_bits):
    return base | (i << colour_bits)
