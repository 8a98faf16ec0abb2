"""Numba kernels only: no I/O, no Python objects.  See :mod:`bemsweep.kernels.stokes`."""

from bemsweep.kernels.kelvin import coulomb, kelvin_traction
from bemsweep.kernels.stokes import (
    blake_image,
    blake_image_pressure,
    blake_image_stress,
    stokeslet,
    stokeslet_pressure,
    stokeslet_stress,
    stokeslet_sum,
    single_layer,
    single_layer_image,
    single_layer_pressure,
    single_layer_pressure_image,
    stress_flux,
    stress_flux_image,
)

__all__ = [
    "coulomb",
    "kelvin_traction",
    "single_layer",
    "single_layer_image",
    "single_layer_pressure",
    "single_layer_pressure_image",
    "stress_flux",
    "stress_flux_image",
    "blake_image",
    "blake_image_pressure",
    "blake_image_stress",
    "stokeslet",
    "stokeslet_pressure",
    "stokeslet_stress",
    "stokeslet_sum",
]
