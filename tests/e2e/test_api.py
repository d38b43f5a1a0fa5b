"""berthcli.api, the library's front door: every command has a function, the functions print
nothing and write nothing until asked, and they give what the command line gives."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from berthcli import api
from berthcli.cli import app
from berthcli.errors import BerthError, ComputationError
from berthcli.io.traces import read_trace

ROOT = Path(__file__).resolve().parents[2]
MB_1MMS = ROOT / "reference_data/mb_1mms.csv"

# the API function behind each command (group commands by their full name)
BEHIND = {
    "import": api.import_trace, "fit-contact": api.fit_contact, "calibrate": api.calibrate,
    "simulate": api.simulate, "validate": api.validate, "mission": api.mission,
    "orbit propagate": api.propagate_orbit, "reference generate": api.generate_reference,
    "realtime": api.realtime, "export fmu": api.export_fmu,
    "identify": api.identify, "campaign generate": api.campaign_generate,
    "campaign validate": api.campaign_validate, "inspect": api.inspect,
    "init": api.init_scenario,
}  # fmt: skip


def commands(typer_app, prefix: str = "") -> set[str]:
    names = {f"{prefix}{c.name or c.callback.__name__}" for c in typer_app.registered_commands}
    for group in typer_app.registered_groups:
        names |= commands(group.typer_instance, f"{prefix}{group.name} ")
    return names


def test_every_command_has_an_api_function():
    assert commands(app) == set(BEHIND)


def test_simulate_gives_what_the_command_line_writes(run_cli, tmp_path, capsys):
    run = api.simulate(trace=MB_1MMS, params=ROOT / "configs/calibrated_1mms.toml")
    assert capsys.readouterr() == ("", "") and list(tmp_path.iterdir()) == []
    out = tmp_path / "sim.csv"
    res = run_cli("simulate", "--trace", MB_1MMS, "--params", ROOT / "configs/calibrated_1mms.toml",
                  "--out", out, "--json")
    assert res.code == 0, res.err
    written = read_trace(out)
    assert run.model == "paper" and run.penetration == "trace"
    assert np.array_equal(run.trace.state_matrix(), written.state_matrix())
    assert json.loads(res.out)["samples"] == run.summary()["samples"] == len(written)


def test_fit_contact_recovers_table_5_and_writes_only_when_asked(tmp_path, capsys):
    fit = api.fit_contact(MB_1MMS)
    assert capsys.readouterr() == ("", "")
    # the bundled trace's clamps are MuJoCo springs of the scenario's Table 5 stiffness
    assert fit.parameters["k_sx"] == pytest.approx(fit.scenario.contact.k_sx, rel=0.01)
    assert fit.problems == [] and fit.warnings == []
    out = tmp_path / "fit.toml"
    fit.write(out)
    assert api.load_params(out).contact.k_sx == fit.parameters["k_sx"]


def test_user_errors_and_failed_computations_raise_their_types(tmp_path):
    with pytest.raises(BerthError, match="--alpha and --fit-alpha: give one or the other"):
        api.fit_contact(MB_1MMS, alpha=1e-8, fit_alpha=True)
    with pytest.raises(BerthError, match="--model: must be one of paper, extended; got 'x'"):
        api.simulate(model="x")
    with pytest.raises(ComputationError, match="not finite"):
        api.propagate_orbit([0, 0, 0, 0, 0, 0], [1e300], a=7e6, mu=1e300)


def test_orbit_states_in_metres_match_the_closed_form():
    # HCW with a circular orbit: a chaser at rest 100 m behind on V-bar stays there
    states, warnings = api.propagate_orbit([-100.0, 0, 0, 0, 0, 0], [0.0, 600.0, 3000.0],
                                           a=7.0e6, model="hcw")
    assert warnings == []
    assert np.allclose(states[:, 0], -100.0, atol=1e-9) and np.allclose(states[:, 1:], 0.0,
                                                                       atol=1e-9)


def test_objects_read_by_the_caller_stand_for_their_files():
    # a library caller passes what it already holds: the run is the one the paths give, and
    # the scenario a trace names is still found from the Trace object's meta
    sc = api.load_scenario(ROOT / "configs/paper_1mms.toml")
    pf = api.load_params(ROOT / "configs/calibrated_1mms.toml")
    tr = read_trace(MB_1MMS)
    by_path = api.simulate(trace=MB_1MMS, scenario=sc.path, params=pf.path)
    by_object = api.simulate(trace=tr, scenario=sc, params=pf)
    np.testing.assert_array_equal(by_object.trace.state_matrix(), by_path.trace.state_matrix())
    assert by_object.trace.meta["scenario"] == by_path.trace.meta["scenario"]
    named = api.simulate(trace=tr, params=pf)
    np.testing.assert_array_equal(named.trace.state_matrix(), by_path.trace.state_matrix())
    fit = api.fit_contact(tr, scenario=sc)
    assert fit.parameters == api.fit_contact(MB_1MMS, scenario=sc.path).parameters
