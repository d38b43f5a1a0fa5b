"""Inputs as the user names them: a relative TRACE or --params found from any folder as a
relative --scenario is (issue 24 item 8 (5)). Traces are the bundled ones or copies."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import assert_user_error

from berthcli.io.traces import COLUMNS, Trace, read_trace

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
