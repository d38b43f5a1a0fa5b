"""``berth simulate``, ``validate`` and ``calibrate`` when ``--scenario`` is a cooperative LPM
scenario (``model = "cooperative"``): options -> :mod:`berthcli.api.coop` -> output."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from berthcli.cli.core import emit_json, wrote
from berthcli.errors import BerthError


def is_coop(scenario: Path | None) -> bool:
    """Whether ``--scenario`` names a cooperative LPM scenario."""
    from berthcli.io.coop_model import is_cooperative_model

    return scenario is not None and is_cooperative_model(scenario)


def refuse(given: dict[str, Any]) -> None:
    """One line for the first option that a cooperative scenario does not take."""
    for option, value in given.items():
        if value not in (None, False, [], ()):
            raise BerthError(f"{option}: not for a cooperative scenario (the composed LPM runs "
                             "with the compiled kernel, its clamps as the scenario says; "
                             "docs/cli.md)")


def is_nbody_trace(trace: Path) -> bool:
    """Whether a trace's sidecar names a layout other than the three-body one."""
    from berthcli.io.sidecar import read_meta
    from berthcli.io.traces import meta_path

    meta = meta_path(trace)
    return meta.is_file() and "layout" in read_meta(meta)


def fit_contact(trace: Path, scenario: Path | None, alpha: float | None, fit_alpha: bool,
                json_out: bool) -> None:
    import sys

    from berthcli import api
    from berthcli.cli.core import warn

    fits = api.fit_contact_grasps(trace, scenario, alpha, fit_alpha)
    warn(f"{trace}: {problem}: not a fit" for problem in fits.problems)
    if json_out:
        emit_json(fits.summary())
    else:
        sys.stdout.write(fits.table())


def simulate(out: Path, scenario: Path, trace: Path | None, t_end: float | None,
             json_out: bool, solver: str | None = None, step: float | None = None,
             substeps: int | None = None) -> None:
    """``--solver fixed`` (``--step``, ``--substeps``): the grasps free-running in the rig's
    scheme; without it the compiled kernel."""
    from berthcli import api
    from berthcli.cli.core import warn

    run = api.simulate_coop(scenario, trace, t_end, solver, step, substeps)
    run.write(out)
    summary = {**run.summary(), "out": str(out)}
    if json_out:
        emit_json(summary)
    else:
        wrote(f"wrote {out}: {summary['samples']} samples; cooperative model, "
              f"{summary['solver']} took "
              f"{summary['wall_s'] * 1e3:.3f} ms for {summary['sim_s']:.6g} s simulated")
    warn(run.warnings)


def validate(scenario: Path, traces: list[Path], out: Path | None, json_out: bool,
             penetration: str | None = None) -> None:
    """``--penetration`` trace or model (free-running grasps); default: the scenario's."""
    from berthcli import api
    from berthcli.cli.core import warn

    run = api.validate_coop(scenario, traces, penetration)
    warn(run.warnings)
    if out is not None:
        run.write(out)
        wrote(f"wrote {out}/")
    if json_out:
        emit_json({"scenario": run.scenario, "penetration": run.penetration,
                   "results": run.results})
    else:
        print(run.table())


COMMAND_DEFAULTS = {"restarts": 1, "starts": 6}  # berth calibrate's defaults that are not None


def calibrate(scenario: Path, traces: list[Path] | None, particles: int | None,
              iterations: int | None, out: Path | None, json_out: bool,
              penetration: str | None = None, **others: Any) -> None:
    """``berth calibrate``'s options (the command's locals): every one but these refused."""
    from berthcli import api
    from berthcli.cli.core import display, log_lines
    from berthcli.io.targets import check_output
    from berthcli.progress import iteration_bar

    refuse({f"--{k.replace('_', '-')}": v for k, v in others.items()
            if v != COMMAND_DEFAULTS.get(k)})
    if out is not None:
        check_output("--out", Path(out), [*(traces or []), scenario])
    with iteration_bar("PSO", display(), log_lines()) as show:
        result = api.calibrate_coop(scenario, traces, particles, iterations, progress=show,
                                    penetration=penetration)
    if out is not None:
        result.write(out)
        wrote(f"wrote {out}: cost {result.record['cost']:.6g}")
    if json_out:
        emit_json({"values": result.values, "cost": result.record["cost"]})
    elif out is None:
        print(result.toml(), end="")
