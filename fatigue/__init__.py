"""Finite-element model of the bit joint and multiaxial variable-amplitude fatigue life."""

from fmus.physics.jit import cache_by_package

cache_by_package(__name__)
