"""A seeded virtual population of Circle of Willis anatomies, from the parametric phantom.

Each patient's lengths, angles, radii, siphon type and PComm variant are drawn from the
distributions in :mod:`anatomy.population._distributions` (sources there and in
``docs/cohort.md``); :func:`sample_patient` redraws until the anatomy is valid and returns
its checked surface (one piece, open at its 13 ports, genus 1) and landmarks.
"""

from ._distributions import (
    DERIVED_RANGES,
    DIAMETER_BOUNDS,
    PCOM_FREQUENCIES,
    SHARED_PARAMETERS,
    SIDE_PARAMETERS,
    SIPHON_FREQUENCIES,
    WEAK_SOURCES,
    Distribution,
    distribution_table,
)
from ._layout import (
    EXPECTED_PORTS,
    InvalidAnatomyError,
    phantom_parameters,
    phantom_shared_parameters,
    population_layout,
)
from ._patient import (
    EXPECTED_GENUS,
    PORT_LANDMARKS,
    Patient,
    PatientMesh,
    check_path_names,
    draw_parameters,
    landmark_names,
    sample_patient,
    write_patient,
)

__all__ = [
    "DERIVED_RANGES",
    "DIAMETER_BOUNDS",
    "EXPECTED_GENUS",
    "EXPECTED_PORTS",
    "PCOM_FREQUENCIES",
    "PORT_LANDMARKS",
    "SHARED_PARAMETERS",
    "SIDE_PARAMETERS",
    "SIPHON_FREQUENCIES",
    "WEAK_SOURCES",
    "Distribution",
    "InvalidAnatomyError",
    "Patient",
    "PatientMesh",
    "check_path_names",
    "distribution_table",
    "draw_parameters",
    "landmark_names",
    "phantom_parameters",
    "phantom_shared_parameters",
    "population_layout",
    "sample_patient",
    "write_patient",
]
