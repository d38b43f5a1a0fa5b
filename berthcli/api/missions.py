"""``berth mission``, ``berth orbit propagate`` and ``berth reference generate``: the hybrid
mission timeline, relative orbital motion, and multibody reference traces."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from berthcli.api.common import PathLike, as_path, bounded, check_choice, load_scenario
from berthcli.errors import BerthError, ComputationError
from berthcli.io.model_spec import DEFAULT_DT, DEFAULT_SAMPLE

if TYPE_CHECKING:
    import numpy as np

    from berthcli.mission.coop import CoopResult
    from berthcli.mission.montecarlo import MonteCarloResult
    from berthcli.mission.records import MissionResult


@bounded("reports", "running the mission")
def mission(
    scenario: PathLike | None = None, out: PathLike | None = None,
    log: Callable[[str], None] | None = None, params: PathLike | None = None,
) -> tuple[MissionResult | CoopResult, Path]:
    """Run the hybrid mission (approach, arm, contact, berthing, unberthing, departure) and
    write its folder (default ``results/mission_<name>/``); returns the result and folder.
    A cooperative mission file (``model = "cooperative"``) runs the two-servicer mission
    (:mod:`berthcli.mission.coop`) and returns its result.
    ``params``: the parameter file whose model runs the contact phase (default: the mission
    file's ``params``, else the scenario's paper LPM)."""
    from berthcli.io.config import bundled
    from berthcli.mission import run_and_write
    from berthcli.mission.coop_config import is_cooperative_mission

    path = as_path(scenario) or bundled("configs/mission_leo.toml")
    if is_cooperative_mission(path):  # two servicers (docs/formats.md, "Cooperative mission")
        from berthcli.mission.coop_mission import run_and_write_coop

        if params is not None:
            raise BerthError(f"--params: {path} is a cooperative mission, whose contact runs "
                             "its scenario's composed LPM (and its params); --params is for "
                             "the single mission")
        return run_and_write_coop(path, as_path(out), log=log)
    return run_and_write(_mission_config(path, params), as_path(out), log=log)


def _mission_config(scenario: PathLike | None, params: PathLike | None):
    """The mission file (default the bundled LEO one) with ``params`` applied when given."""
    from berthcli.io.config import bundled
    from berthcli.mission import load_mission

    cfg = load_mission(as_path(scenario) or bundled("configs/mission_leo.toml"))
    return cfg if params is None else cfg.with_params(as_path(params))


@bounded("reports", "running the Monte Carlo missions")
def mission_monte_carlo(
    runs: int, *, scenario: PathLike | None = None, out: PathLike | None = None,
    seed: int | None = None, workers: int | None = None, scheduler: str | None = None,
    params: PathLike | None = None,
) -> tuple[MonteCarloResult, Path]:
    """``runs`` dispersed missions on Dask (:mod:`berthcli.mission.montecarlo`), written to
    ``out`` (default ``results/mission_<name>_mc/``); returns the result and the folder.
    ``params`` as :func:`mission`; ``seed`` default :data:`~berthcli.io.config.DEFAULT_SEED`."""
    from berthcli.io.atomic import check_owned
    from berthcli.io.config import DEFAULT_SEED
    from berthcli.io.targets import safe_name
    from berthcli.mission.montecarlo import run_monte_carlo, write_outputs

    cfg = _mission_config(scenario, params)
    seed = DEFAULT_SEED if seed is None else seed
    target = Path(out) if out is not None else Path("results") / f"mission_{safe_name(cfg.name)}_mc"
    check_owned("--out", target)
    result = run_monte_carlo(cfg, runs, seed, workers=workers, scheduler=scheduler)
    return result, write_outputs(result, target)


@bounded("light", "propagating the orbit")
def propagate_orbit(
    state: Sequence[float], times: Sequence[float], *, a: float, e: float = 0.0,
    theta0: float = 0.0, model: str = "ya", body: str = "earth", mu: float | None = None,
    frame: str = "lvlh",
) -> tuple[np.ndarray, list[str]]:
    """The chaser's state relative to the target at ``times`` (s) from ``state`` at t = 0
    (x, y, z, vx, vy, vz in m, m/s, ``frame``); ``a`` in m. Returns the states and warnings."""
    import warnings

    import numpy as np

    from berthcli.mission import orbits, relative_motion

    choices = {"--model": (model, relative_motion.MODELS), "--body": (body, tuple(orbits.BODIES)),
               "--frame": (frame, orbits.FRAMES)}
    for option, (value, allowed) in choices.items():
        check_choice(option, value, allowed)
    for option, value in (("--a-km", a), ("--e", e), ("--theta0", theta0), ("--mu", mu)):
        if value is not None and not math.isfinite(value):
            raise BerthError(f"{option}: must be finite, got {value}")
    if not 0.0 <= e < 1.0:
        raise BerthError(f"--e: must satisfy 0 <= e < 1 (a closed orbit), got {e:g}")
    if mu is not None and not mu > 0:
        raise BerthError(f"--mu: must be > 0 m^3/s^2, got {mu:g}")
    if not a <= orbits.MAX_SEMI_MAJOR_AXIS:
        raise BerthError(f"--a-km: must be <= {orbits.MAX_SEMI_MAJOR_AXIS / 1e3:g} km, got "
                         f"{a / 1e3:g}")
    central = orbits.get_body(body, mu=mu)
    if not a * (1.0 - e) > central.radius:
        raise BerthError(
            f"--a-km: periapsis a(1-e) = {a * (1.0 - e) / 1e3:g} km is not above the "
            f"{central.name}'s radius {central.radius / 1e3:g} km"
        )
    orbit = orbits.Orbit(a, e, theta0, central)
    if model == "two-body" and len(times):
        far = max(times, key=abs)
        why = relative_motion.two_body_span_problem(orbit, far)
        if why is not None:
            raise BerthError(f"--times: {why}")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", relative_motion.EccentricityWarning)
        states = relative_motion.propagate(model, orbit, list(state), list(times), t0=0.0,
                                           frame=frame)
    if not np.isfinite(states).all():
        i = int(np.argmax(~np.isfinite(states).all(axis=1)))
        raise ComputationError(f"orbit propagate: the state at t = {times[i]:g} s is not finite "
                               f"(overflow: --mu {central.mu:g} m^3/s^2, --a-km {a / 1e3:g}?)")
    return states, [str(w.message) for w in caught]


@bounded("kernels", "generating the multibody reference")
def generate_reference(
    out: PathLike, *, scenario: PathLike | None = None, duration: float | None = None,
    dt: float = DEFAULT_DT, sample: float = DEFAULT_SAMPLE, log: bool = True,
    progress: Callable[[str], None] | None = None,
) -> list[Path]:
    """Multibody reference traces from a MuJoCo model (the ``multibody`` extra): the scenario's
    ``[reference]`` one, default the bundled; a cooperative scenario (``[servicers]``) runs
    ``coop.xml`` (:mod:`berthcli.multibody.coop_trace`);
    returns the CSV paths written. ``log``: the wall time on stderr; ``progress(message)``:
    told before the MuJoCo run."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        raise BerthError(
            'berth reference needs MuJoCo, the optional extra: pip install -e ".[multibody]"'
        ) from None
    from berthcli.multibody.generate import generate

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise BerthError(f"--out: {out} exists and is not a folder")
    from berthcli.io.coop_config import is_cooperative, load_coop_scenario

    if scenario is not None and is_cooperative(scenario):  # [servicers]: two arms, one target
        from berthcli.multibody.coop_trace import generate as generate_coop

        return generate_coop(load_coop_scenario(scenario), out, duration=duration, dt=dt,
                             sample=sample, log=log, progress=progress)
    return generate(load_scenario(scenario), out, duration=duration, dt=dt, sample=sample,
                    log=log, progress=progress)
