"""berth as a library: one function per command, each returning a result object.

    from berthcli import api

    fit = api.fit_contact("reference_data/mb_1mms.csv")
    cal = api.calibrate(["reference_data/mb_1mms.csv"], particles=20, iterations=30)
    cal.write("params.toml")
    sim = api.simulate(trace="reference_data/mb_1mms.csv", params="params.toml")
    run = api.validate()                      # every bundled scenario, cross and blind hold-outs
    run.write_report("results")

Arguments are what the command line takes (paths, names, numbers); where a function reads a
scenario, a parameter file or a trace with them (fit_contact, calibrate, identify, simulate,
free_running, realtime), each may also be the object already read (:func:`load_scenario`,
:func:`load_params`, :func:`read_trace`). The defaults are the scenario's (docs/formats.md),
and a scenario not given is the one the trace names, else ``configs/paper_1mms.toml``
(:func:`berthcli.io.inputs.command_inputs`). Bad input raises
:class:`~berthcli.errors.BerthError`, a computation that fails
:class:`~berthcli.errors.ComputationError`; the CLI turns them into exit codes 2 and 1. Nothing
is printed: warnings and notes come back on the result (``warnings``, ``note``), and nothing is
written until a ``write`` method is called. Heavy modules are imported inside the functions.
"""

from __future__ import annotations

from berthcli.api.calibration import (
    CalibrationResult,
    calibrate,
    identifiability_of,
    identify,
    output_files,
)
from berthcli.api.campaign import campaign_generate, campaign_validate
from berthcli.api.common import (
    MODELS,
    PathLike,
    Window,
    load_params,
    load_scenario,
    read_trace,
)
from berthcli.api.coop import calibrate_coop, fit_contact_grasps, simulate_coop, validate_coop
from berthcli.api.coop_fmu import export_fmu_coop
from berthcli.api.missions import generate_reference, mission, mission_monte_carlo, propagate_orbit
from berthcli.api.model import InitResult, InspectResult, init_scenario, inspect
from berthcli.api.run import (
    FreeRunning,
    RealtimeResult,
    SimulationResult,
    export_fmu,
    free_running,
    realtime,
    simulate,
)
from berthcli.api.traces import ContactFitResult, fit_contact, import_trace
from berthcli.api.validation import ValidationRun, validate, validation_cases
from berthcli.io.config import PENETRATIONS

__all__ = [
    "calibrate_coop",
    "export_fmu_coop",
    "fit_contact_grasps",
    "simulate_coop",
    "validate_coop",
    "CalibrationResult",
    "ContactFitResult",
    "FreeRunning",
    "InitResult",
    "InspectResult",
    "MODELS",
    "PENETRATIONS",
    "PathLike",
    "RealtimeResult",
    "SimulationResult",
    "ValidationRun",
    "Window",
    "calibrate",
    "campaign_generate",
    "campaign_validate",
    "export_fmu",
    "fit_contact",
    "free_running",
    "generate_reference",
    "identifiability_of",
    "identify",
    "import_trace",
    "init_scenario",
    "inspect",
    "load_params",
    "load_scenario",
    "mission",
    "mission_monte_carlo",
    "output_files",
    "propagate_orbit",
    "read_trace",
    "realtime",
    "simulate",
    "validate",
    "validation_cases",
]
