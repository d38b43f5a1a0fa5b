"""Inputs as the user names them: a relative TRACE or --params found from any folder as a
relative --scenario is (issue 24 item 8 (5)), and a --stages horizon at the trace's last sample
(item 8 (4)). Traces are the bundled ones or cut from them."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import assert_user_error

from berthcli.io.columns import COLUMNS
from berthcli.io.traces import Trace, read_trace

REPO = Path(__file__).resolve().parents[2]
CONFIGS = REPO / "configs"
DATA = REPO / "reference_data"


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def copy_trace(src: Path, dest: Path) -> Path:
    """A bundled trace written again, without its sidecar."""
    truth = read_trace(src)
    Trace({c: truth.data[c] for c in COLUMNS}).write(dest)
    dest.with_name(dest.stem + ".meta.json").unlink()
    return dest


# --------------------------------------------------------------------------------------------
def test_bundled_traces_and_parameter_files_are_found_from_any_folder(run_cli, in_tmp):
    """A relative TRACE and --params resolve as a relative --scenario does: from the current
    folder, else from the project's."""
    res = run_cli("fit-contact", "reference_data/mb_1mms.csv", "--json")
    assert res.code == 0, res.err
    res = run_cli("simulate", "--trace", "reference_data/mb_3mms.csv", "--params",
                  "configs/calibrated_3mms.toml", "--scenario", "configs/paper_3mms.toml",
                  "--out", "sim.csv")
    assert res.code == 0, res.err
    assert len(read_trace(in_tmp / "sim.csv")) == 251
    assert_user_error(run_cli("fit-contact", "reference_data/nope.csv"),
                      "reference_data/nope.csv: file not found")


def test_a_file_in_the_current_folder_wins_over_the_projects(run_cli, in_tmp):
    (in_tmp / "reference_data").mkdir()
    copy_trace(DATA / "mb_1mms.csv", in_tmp / "reference_data/mb_3mms.csv")
    assert read_trace("reference_data/mb_3mms.csv").path == Path("reference_data/mb_3mms.csv")
    assert read_trace("reference_data/mb_1mms.csv").path == DATA / "mb_1mms.csv"


def test_stages_accept_a_horizon_within_one_sample_of_the_end(monkeypatch, tmp_path):
    """A 0.5 s trace sampled every 1e-4 s whose last sample is at 0.4999 s: --stages 0.025,0.5
    was refused; the polish now runs over the whole trace, the swarm over its first 25 ms."""
    from berthcli import api
    from berthcli.fit import calibrate as cal_mod

    full = read_trace(DATA / "mb_1mms_long.csv")
    short = tmp_path / "short.csv"
    Trace({c: v[:-1] for c, v in full.data.items()}).write(short)
    seen = {}

    def fake(scenario, refs, long_traces=None, **_):
        seen["swarm"], seen["polish"] = refs, long_traces
        raise RuntimeError("stop here")

    monkeypatch.setattr(cal_mod, "calibrate", fake)
    with pytest.raises(RuntimeError, match="stop here"):
        api.calibrate([short], scenario=CONFIGS / "paper_1mms.toml", stages=(0.025, 0.5))
    (swarm,), (polish,) = seen["swarm"], seen["polish"]
    assert len(swarm) == 251 and swarm.t[-1] == pytest.approx(full.t[250], abs=1e-12)
    assert len(polish) == 5000 and polish.t[-1] == full.t[-2]
    from berthcli.errors import BerthError

    with pytest.raises(BerthError, match="--stages 6.975:7.4752 is outside the data"):
        api.calibrate([short], scenario=CONFIGS / "paper_1mms.toml", stages=(0.025, 0.5002))
