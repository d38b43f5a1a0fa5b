"""Conventions every command shares (docs/cli.md, "Conventions"): --version, shell completion,
--json on every command, --quiet / -v, progress only on a terminal."""

from __future__ import annotations

import json
from pathlib import Path

import typer.main
from test_mission import SHORT, _config

from berthcli import __version__
from berthcli.cli import app

ROOT = Path(__file__).resolve().parents[2]
TRACE = ROOT / "reference_data" / "mb_1mms.csv"


def leaf_commands(group=None, prefix: str = "berth") -> dict:
    group = group or typer.main.get_command(app)
    out = {}
    for name, cmd in group.commands.items():
        if hasattr(cmd, "commands"):
            out |= leaf_commands(cmd, f"{prefix} {name}")
        else:
            out[f"{prefix} {name}"] = cmd
    return out


def test_version(run_cli):
    res = run_cli("--version")
    assert (res.code, res.out, res.err) == (0, f"berth {__version__}\n", "")


def test_show_completion_bash_prints_the_script(run_cli, monkeypatch):
    # typer reads the shell from the process tree unless told not to; with no shell above the
    # test (a CI runner, a re-parented job) "bash" would be ignored and no shell found
    monkeypatch.setenv("_TYPER_COMPLETE_TEST_DISABLE_SHELL_DETECTION", "1")
    res = run_cli("--show-completion", "bash")
    assert res.code == 0, res.err
    assert "_berth_completion()" in res.out
    assert "_BERTH_COMPLETE=complete_bash" in res.out
    assert "complete -o default -F _berth_completion berth" in res.out


def test_every_command_has_json():
    lacking = [path for path, cmd in leaf_commands().items()
               if not any("--json" in p.opts for p in cmd.params)]
    assert lacking == []


def test_import_json(run_cli, tmp_path):
    res = run_cli("import", TRACE, "--out", tmp_path / "t.csv", "--json")
    assert res.code == 0, res.err
    got = json.loads(res.out)
    assert (got["samples"], got["t0"], got["t1"]) == (251, 6.975, 7.0)
    assert got["out"] == str(tmp_path / "t.csv") and got["columns"][0] == "t"


def test_reference_generate_json(run_cli, tmp_path):
    from berthcli.io.traces import sha256_file

    res = run_cli("reference", "generate", "--duration", "0.002", "--out", tmp_path, "--json")
    assert res.code == 0, res.err
    path = tmp_path / "mb_1mms.csv"
    assert json.loads(res.out) == {"traces": [{"path": str(path), "sha256": sha256_file(path)}]}


def test_export_fmu_json(run_cli, free_params, tmp_path):
    res = run_cli("export", "fmu", "--params", free_params["paper"], "--out", tmp_path / "x.fmu",
                  "--json")
    assert res.code == 0, res.err
    got = json.loads(res.out)
    assert got["identifier"] == "berth_paper" and got["out"] == str(tmp_path / "x.fmu")
    assert {"name": "m1", "causality": "parameter", "unit": "kg"} in got["variables"]


def test_mission_json_without_monte_carlo(run_cli, tmp_path):
    out = tmp_path / "out"
    res = run_cli("mission", "--scenario", _config(tmp_path, **SHORT), "--out", out, "--json")
    assert res.code == 0, res.err
    got = json.loads(res.out)
    assert got == {**json.loads((out / "summary.json").read_text()), "out": str(out)}


def test_quiet_leaves_results_and_warnings_only(run_cli, tmp_path):
    out = tmp_path / "t.csv"
    loud = run_cli("import", TRACE, "--out", out)
    assert loud.err.startswith(f"wrote {out}: 251 samples")
    quiet = run_cli("--quiet", "import", TRACE, "--out", tmp_path / "q.csv")
    assert (quiet.code, quiet.err) == (0, "")
    both = run_cli("-q", "-v", "import", TRACE, "--out", tmp_path / "b.csv")
    assert both.code == 2 and both.err == "berth: error: --quiet and --verbose: give one of them\n"


def test_calibrate_shows_nothing_extra_when_not_a_terminal(run_cli):
    """capsys' stderr is no terminal: no progress, only the notes a run always has; -v logs the
    iterations as lines."""
    args = ("calibrate", TRACE, "--iterations", "3", "--particles", "4", "--no-polish")
    res = run_cli(*args)
    assert res.code == 0, res.err
    assert "iteration" not in res.err and "\r" not in res.err
    assert res.err.splitlines() == [
        "berth: contact parameters: fitted to the trace(s) as fit-contact does "
        "(alpha = 6.17e-08 s)"]
    loud = run_cli("-v", *args)
    assert [x for x in loud.err.splitlines() if "iteration" in x][0].startswith(
        "berth: PSO: iteration 1/3, best cost ")


def test_calibrate_shows_the_bar_on_a_terminal(run_cli, monkeypatch):
    """On a terminal the swarm's bar (iterations, best cost) and then the polish are shown on
    stderr; stdout keeps the table only."""
    import berthcli.progress

    monkeypatch.setattr(berthcli.progress, "on_terminal", lambda: True)
    res = run_cli("calibrate", TRACE, "--iterations", "3", "--particles", "4")
    assert res.code == 0, res.err
    bar = [x for x in res.err.splitlines() if x.startswith("PSO")]
    assert bar and " 3/3 best cost " in bar[-1]
    assert any(x.startswith("least-squares polish") for x in res.err.splitlines())
    assert "PSO" not in res.out and res.out.startswith("### Calibrated arm parameters")


def test_every_summary_is_a_whole_sentence_in_the_listing(run_cli):
    """click cuts a summary at the listing's width with "..." ("Run the LPM (the paper's
    equation 7, or the extended..."), or at the first word ending in '.' ("Run the LPM (paper
    eq."). Each line of `berth --help` and of a group's help is one whole sentence."""
    for args in ([], ["export"], ["orbit"], ["reference"], ["campaign"]):
        res = run_cli(*args, "--help")
        assert res.code == 0, res.err
        listing = res.out.split("Commands:\n", 1)[1].strip().splitlines()
        assert listing, args
        for line in listing:
            name, summary = line.split(None, 1)
            assert summary.endswith(".") and not summary.endswith("..."), (args, line)


def test_shipped_traces_record_the_checksum_of_the_shipped_scenario():
    """Each MuJoCo trace's meta names its scenario file and its sha256 as generated: a scenario
    edited since (without regenerating) would make that record false."""
    from berthcli.io.traces import sha256_file

    metas = sorted((ROOT / "reference_data").glob("mb_*.meta.json"))
    assert len(metas) == 6
    for meta in metas:
        scenario = json.loads(meta.read_text())["scenario"]
        assert sha256_file(ROOT / "configs" / scenario["file"]) == scenario["sha256"], meta.name


def test_a_single_valued_option_given_twice_is_refused(run_cli, tmp_path):
    params = ROOT / "configs" / "calibrated_1mms.toml"
    res = run_cli("simulate", "--params", params, "--params=other.toml", "--out", tmp_path / "s")
    assert res.code == 2 and res.err == (
        "berth: error: --params: given twice; give it once (a second value would silently "
        "replace the first)\n")
    res = run_cli("calibrate", "--polish", "--no-polish")
    assert res.err.startswith("berth: error: --no-polish: given twice (as --polish before)")
    assert not list(tmp_path.iterdir())


def test_old_spellings_are_hidden_aliases(run_cli, tmp_path):
    """validate's --report-dir is now --out and orbit's --t is --times, as elsewhere; the old
    spellings still work (scripts use them) but are not in --help."""
    args = ("orbit", "propagate", "--a", "7000", "--state", "-100,0,0,0,0,0", "--json")
    assert run_cli(*args, "--t", "0,600").out == run_cli(*args, "--times", "0,600").out
    both = run_cli(*args, "--t", "0", "--times", "1")
    assert both.err == "berth: error: --t: the old spelling of --times; give one of them\n"
    assert "--t " not in run_cli("orbit", "propagate", "--help").out
    help_text = run_cli("validate", "--help").out
    assert "--out" in help_text and "--report-dir" not in help_text
    res = run_cli("validate", "--out", tmp_path / "a", "--report-dir", tmp_path / "b")
    assert res.err == "berth: error: --report-dir: the old spelling of --out; give one of them\n"


def test_validate_refuses_rk4_saying_why_and_simulate_lists_it(run_cli):
    res = run_cli("validate", "--solvers", "kernel,rk4")
    assert res.code == 2 and res.err == (
        "berth: error: --solvers: rk4 is the accuracy reference (fixed-step RK4 at 0.25 µs), "
        "not a solver of Table 7; run it with berth simulate --solver rk4\n")
    assert "rk4 (the accuracy reference" in " ".join(run_cli("simulate", "--help").out.split())


def test_mission_given_a_scenario_file_says_so(run_cli, tmp_path):
    res = run_cli("mission", "--scenario", ROOT / "configs" / "paper_1mms.toml", "--out",
                  tmp_path / "m")
    assert res.code == 2 and res.err == (
        f"berth: error: {ROOT / 'configs' / 'paper_1mms.toml'}: this is a scenario file (the LPM "
        "case: [masses], [window]); mission wants a mission file, e.g. "
        "configs/mission_leo.toml, whose scenario key names the scenario\n")


def test_a_shipped_scenario_is_found_from_outside_the_repository(run_cli, tmp_path,
                                                                 monkeypatch):
    """`--scenario configs/paper_3mms.toml` from another folder is the project's file, as the
    default scenario is; a file of that name in the current folder wins."""
    monkeypatch.chdir(tmp_path)
    res = run_cli("simulate", "--scenario", "configs/paper_3mms.toml", "--out", "s.csv",
                  "--json")
    assert res.code == 0, res.err
    meta = json.loads((tmp_path / "s.meta.json").read_text())
    # recorded by its repository name, wherever berth is installed (a wheel: not site-packages)
    assert meta["scenario"] == "configs/paper_3mms.toml"
