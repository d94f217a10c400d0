"""Foundations: lattices and their layouts, arithmetic modes, the distributions and their
exact word-to-level maps, key derivation, the tie rule, one-cell writes, devices and the
machine. Imports nothing else of jaxshear."""
