"""Kinetic theory of the checks and reports, the same Rust functions,
each applied elementwise to a float or a numpy array.

Haff's law (Eq. 4), the Enskog time t_E (Eq. 5), the contact probability
g_2 (Henderson) / g_3 (Carnahan-Starling), the collision frequency (Eq. 6),
the J equation (Eq. 7-8; third order or Psi_LM) and the 2D global equation
of state. Equation numbers are those of Luding, Pramana 64, 893 (2005).
"""

from ._hardsoft import (
    collision_frequency,
    collisions_per_particle,
    contact_probability,
    enskog_time,
    haff_collision_frequency,
    haff_energy,
    j_correction,
    j_peak,
    j_solution,
    pressure_elastic,
    pressure_global_2d,
    scaled_time,
)

#: Eq. (6): the collision frequency per particle, f_c = sqrt(E) / t_E(0).
eq6 = collision_frequency


def g2(nu):
    """Henderson's contact probability of discs, g_2(nu) (contact_probability(2, nu))."""
    return contact_probability(2, nu)


def g3(nu):
    """Carnahan-Starling's contact probability of spheres, g_3(nu) (contact_probability(3, nu))."""
    return contact_probability(3, nu)

__all__ = [
    "haff_energy",
    "enskog_time",
    "contact_probability",
    "g2",
    "g3",
    "scaled_time",
    "collision_frequency",
    "eq6",
    "haff_collision_frequency",
    "collisions_per_particle",
    "j_correction",
    "j_solution",
    "j_peak",
    "pressure_elastic",
    "pressure_global_2d",
]
