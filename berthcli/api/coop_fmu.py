"""``berth export fmu --scenario`` of a cooperative LPM scenario (``model = "cooperative"``):
the composed LPM with every grasp free-running as an FMI 2.0 co-simulation FMU
(:mod:`berthcli.fmu.coop`; README, "Hand the FMU to a rig")."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from berthcli.api.common import PathLike, fmu_options

EXPERIMENT = 0.5  # s: the modelDescription's default experiment (or the trace's end, earlier)


def export_fmu_coop(out: PathLike, scenario: PathLike, trace: PathLike | None = None,
                    step: float | None = None, substeps: int | None = None) -> Any:
    """Write the cooperative scenario's composed LPM, free-running (each grasp's jaws as
    hinged bodies, docs/models.md "Assembly"), as an FMU: the scenario's parameters (its
    ``params`` file's calibrated values), the initial state from the first sample of ``trace``
    (default: the scenario's), the step and substeps of ``--solver fixed``. Returns
    :class:`berthcli.fmu.export.ExportedFMU`."""
    import numpy as np

    from berthcli.api.coop import reference_trace, scenario_model
    from berthcli.fit import coop
    from berthcli.fmu import coop as fmu_coop

    step, substeps = fmu_options(out, step, substeps)
    model = scenario_model(scenario, "model")
    ref = reference_trace(model, trace)
    case = coop.case_of(model, ref, EXPERIMENT)
    a = coop.assembly_of(model, case.captures)
    origin = [x for b in case.bodies for x in ref.body_positions(b)[0]]
    calibrated = model.params if model.params is not None else model.path
    sources = {"arms and grasps": f"{calibrated} [servicers.*]",
               "masses, geometry and jaws": f"{model.path} [target], [servicers.*]",
               "contact and friction": f"{model.path} [contact], [friction]"}
    what = (f"berth free-running cooperative LPM ({model.path.name}: {len(model.servicers)} "
            f"servicers on one target, each grasp's jaws its own), arms and grasps from "
            f"{calibrated.name}; initial state from the first sample of {Path(ref.path).name}")
    exported = fmu_coop.export_coop(model, case, a, np.asarray(origin, dtype=float),
                                    float(case.t[0]), float(case.t[-1]), step, substeps,
                                    Path(out), what)
    return replace(exported, sources=sources)
