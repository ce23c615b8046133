"""Simulate lab tests with a parameter set: the bridge from CSV data to the device simulator."""

from __future__ import annotations

import numpy as np

from mfdopt.errors import InputError
from mfdopt.identification.labdata import LabTest
from mfdopt.identification.signals import drive_from_samples
from mfdopt.models.parameters import ParameterSet
from mfdopt.simulate.device import DeviceResponse, DeviceSimulator, DriveInput


def actuation_for_test(test: LabTest, params: ParameterSet) -> np.ndarray:
    """Actuation per sample [Pa or N] for simulating ``test`` with ``params``.

    A file with an actuation column or header constant must match the kind of
    the parameter set. A file without one is taken at the set's nominal
    actuation (constant), which is how sets fitted with constant levels are
    meant to be used; an :class:`mfdopt.errors.InputWarning` says so.
    """
    if test.actuation is not None:
        if params.actuation_kind not in ("none", test.actuation_kind):
            raise InputError(
                f"{test.path}: the file gives {test.actuation_kind} but parameter set "
                f"{params.name!r} is driven by {params.actuation_kind}; use a matching set"
            )
        return np.asarray(test.actuation, float)
    if params.actuation_kind != "none":
        import warnings

        from mfdopt import units
        from mfdopt.errors import InputWarning

        # no file name in the text: the CLI prints a repeated text once, for every file
        if params.actuation_kind == "pressure":
            nominal = params.actuation_nominal
            value = f"{nominal:.6g} Pa ({nominal / units.PSI:.5g} psi)"
            hint = "# pressure_psi: 1500"
        else:
            value = f"{params.actuation_nominal:.6g} N"
            hint = "# tension_N: 160"
        warnings.warn(
            f"test file(s) without a {params.actuation_kind} column or header: simulated at the "
            f"nominal {value} of {params.name}; add e.g. '{hint}' to a file to say otherwise",
            InputWarning, stacklevel=2)
    return np.full(test.n, float(params.actuation_nominal))


def drive_from_test(test: LabTest, actuation: np.ndarray) -> DriveInput:
    """Displacement-driven input of a lab test (reversals from the measured displacement)."""
    return drive_from_samples(test.time, test.displacement, test.velocity, actuation)


def simulate_lab_test(
    params: ParameterSet, test: LabTest, simulator: DeviceSimulator | None = None
) -> DeviceResponse:
    """Simulate the device along a lab test's measured displacement.

    Parameters
    ----------
    params : ParameterSet
    test : LabTest
    simulator : DeviceSimulator, optional
        Reuse a simulator (and its compiled Functions) across calls.

    Returns
    -------
    DeviceResponse
        Model force [N] at the test's samples, starting from the first measured force.
    """
    sim = simulator or DeviceSimulator(params.model)
    drive = drive_from_test(test, actuation_for_test(test, params))
    return sim.simulate(params, drive, f0=float(test.force[0]))
