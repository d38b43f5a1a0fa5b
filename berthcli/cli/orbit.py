"""``berth orbit propagate``: relative orbital motion of the chaser for the approach phase."""

from __future__ import annotations

from typing import Annotated

import typer

from berthcli.cli.core import (
    JsonOpt,
    _parse_numbers,
    command_group,
    emit_json,
    number,
    spelled,
    warn,
)
from berthcli.errors import BerthError

orbit_app = command_group(
    "orbit", "Relative orbital motion for the approach phase: HCW, Yamanaka-Ankersen, two-body.",
    short_help="Relative orbital motion for the approach phase.",
)


@orbit_app.command(
    "propagate",
    short_help="Propagate a relative state (HCW, YA, two-body).",
    epilog="Example: berth orbit propagate --model ya --body earth --a-km 7500 --e 0.1 "
    "--theta0 0.5 --state -100,0,0,0,0,0 --frame lvlh --times 0,600,1200 --json",
)
def orbit_propagate_cmd(
    state: Annotated[
        str,
        typer.Option("--state", help="Relative state at t = 0: x,y,z,vx,vy,vz (m, m/s) in "
                     "--frame."),
    ],
    a_km: Annotated[
        float | None,
        typer.Option("--a-km", parser=number("--a-km"),
                     help="Required: the target orbit's semi-major axis, km (a mission TOML's "
                     "[orbit] a is in m)."),
    ] = None,
    a_old: Annotated[
        float | None,
        typer.Option("--a", parser=number("--a"), hidden=True, help="Old spelling of --a-km."),
    ] = None,
    times: Annotated[
        str | None,
        typer.Option("--times", help="Required: output times T1[,T2,...] in s from t = 0."),
    ] = None,
    times_old: Annotated[
        str | None, typer.Option("--t", hidden=True, help="Old spelling of --times.")
    ] = None,
    e: Annotated[
        float, typer.Option("--e", parser=number("--e"),
                            help="Target orbit eccentricity, 0 <= e < 1.")
    ] = 0.0,
    theta0: Annotated[
        float, typer.Option("--theta0", parser=number("--theta0"),
                            help="Target true anomaly at t = 0, rad.")
    ] = 0.0,
    model: Annotated[
        str, typer.Option("--model", metavar="[hcw|ya|two-body]",
                          help="hcw (circular), ya (Yamanaka-Ankersen, any e) or "
                          "two-body (nonlinear reference).")
    ] = "ya",
    body: Annotated[str, typer.Option("--body", metavar="[earth|moon]",
                                                      help="Central body.")] = "earth",
    mu: Annotated[
        float | None,
        typer.Option("--mu", parser=number("--mu"), help="Override the body's mu, m^3/s^2."),
    ] = None,
    frame: Annotated[
        str, typer.Option("--frame", metavar="[hill|lvlh]",
                          help="hill (R, along-track, H) or lvlh (V-bar, -H, R-bar).")
    ] = "lvlh",
    json_out: JsonOpt = False,
) -> None:
    """Propagate a chaser's state relative to the target; print the states at the given times."""
    from berthcli import api

    a_km, _ = spelled("--a-km", a_km, "--a", a_old)
    if a_km is None:
        raise BerthError("--a-km: required, the semi-major axis in km, e.g. --a-km 6778")
    times, option = spelled("--times", times, "--t", times_old)
    if times is None:
        raise BerthError("--times: required, e.g. --times 0,600")
    ts = _parse_numbers(option, times)
    states, warnings = api.propagate_orbit(
        _parse_numbers("--state", state, 6), ts, a=a_km * 1e3, e=e, theta0=theta0, model=model,
        body=body, mu=mu, frame=frame)
    warn(warnings)
    if json_out:
        emit_json({"t": ts, "states": states.tolist()})
        return
    print("  ".join(f"{h:>17}" for h in ("t_s", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s",
                                          "vz_m_s")))
    for t, row in zip(ts, states, strict=True):
        print("  ".join(f"{v:>17.10g}" for v in (t, *row)))
