"""Hypothesis strategies shared by the theory's property tests."""

from __future__ import annotations

from hypothesis import strategies as st

from rubexp.rig import Rig


@st.composite
def rigs(draw: st.DrawFn) -> Rig:
    """A random rig over the ranges the theory's closed forms are tested on."""
    return Rig(
        name="random",
        rotor_mass_kg=draw(st.floats(0.1, 5.0)),
        rotor_natural_frequency_hz=draw(st.floats(5.0, 40.0)),
        rotor_loss_factor=draw(st.floats(0.005, 0.2)),
        contact_radius_m=draw(st.floats(1e-3, 2e-2)),
        stator_mass_kg=draw(st.floats(0.1, 5.0)),
        stator_natural_frequency_hz=draw(st.floats(5.0, 40.0)),
        stator_loss_factor=draw(st.floats(0.005, 0.2)),
        clearance_m=draw(st.floats(1e-4, 3e-3)),
        eccentricity_m=draw(st.floats(1e-5, 1e-3)),
        friction_coefficient=draw(st.floats(0.05, 0.8)),
    )
