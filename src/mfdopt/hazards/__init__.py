"""Hazards applied to the buildings: wind, blast, ground motions, design spectra.

Every generator is a pure function of its parameters (frozen dataclasses with
documented defaults) and, where random, of a seed. Outputs are dataclasses
holding ``time [s]`` and SI arrays.
"""

from mfdopt.hazards.blast import BlastLoad, BlastParams, blast_floor_forces, oklahoma_city
from mfdopt.hazards.ground_motion import (
    SHIPPED,
    GroundMotion,
    displacement_test_history,
    list_shipped,
    load_shipped,
    read_record,
)
from mfdopt.hazards.spectra import (
    Spectrum,
    asce7_design_spectrum,
    asce7_parameters,
    asce7_site_coefficients,
    response_spectrum,
    scale_to_spectrum,
)
from mfdopt.hazards.wind import (
    WindLoad,
    WindParams,
    boston_tall,
    shizuoka_short,
    target_coherence,
    target_psd,
    tributary_areas,
    wind_floor_forces,
)

__all__ = [
    "SHIPPED",
    "BlastLoad",
    "BlastParams",
    "GroundMotion",
    "Spectrum",
    "WindLoad",
    "WindParams",
    "asce7_design_spectrum",
    "asce7_parameters",
    "asce7_site_coefficients",
    "blast_floor_forces",
    "boston_tall",
    "displacement_test_history",
    "list_shipped",
    "load_shipped",
    "oklahoma_city",
    "read_record",
    "response_spectrum",
    "scale_to_spectrum",
    "shizuoka_short",
    "target_coherence",
    "target_psd",
    "tributary_areas",
    "wind_floor_forces",
]
