"""The bundled commands from a folder outside the checkout, as a user of an installed berth runs
them (issue "Hostile input II" item 3). The suite runs these on the editable install; .ci/run
runs them again (``-m installed``) on the wheel installed into a fresh environment, from a
folder outside the repository, with ``BERTH_EXPECT_LAYOUT=wheel``: then berthcli and its data
must come from site-packages, not from this checkout."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

import berthcli
from berthcli.io.config import bundled
from berthcli.io.paths import bundled_root

pytestmark = pytest.mark.installed

PACKAGE = Path(berthcli.__file__).resolve().parent
CHECKOUT = Path(__file__).resolve().parents[2]


@pytest.fixture
def elsewhere(tmp_path, monkeypatch):
    """A current folder outside the checkout and the package."""
    work = tmp_path / "elsewhere"
    work.mkdir()
    monkeypatch.chdir(work)
    return work


def test_the_data_come_from_the_install():
    layout = os.environ.get("BERTH_EXPECT_LAYOUT")
    wheel = PACKAGE / "_bundled"
    if layout == "wheel":
        assert not PACKAGE.is_relative_to(CHECKOUT), PACKAGE
        assert bundled_root() == wheel
    elif layout == "editable":
        assert PACKAGE == CHECKOUT / "berthcli" and bundled_root() == CHECKOUT
    else:
        assert bundled_root() in (wheel, PACKAGE.parent)
    assert bundled("configs/paper_1mms.toml").is_file()


def test_simulate_default_and_a_bundled_scenario_by_its_relative_name(run_cli, elsewhere):
    res = run_cli("simulate", "--out", "x.csv")
    assert res.code == 0, res.err
    assert json.loads((elsewhere / "x.meta.json").read_text())["scenario"] == \
        "configs/paper_1mms.toml"
    res = run_cli("simulate", "--scenario", "configs/paper_3mms.toml", "--out", "y.csv")
    assert res.code == 0, res.err
    assert json.loads((elsewhere / "y.meta.json").read_text())["scenario"] == \
        "configs/paper_3mms.toml"
    res = run_cli("simulate", "--trace", "reference_data/mb_3mms_long.csv", "--params",
                  "configs/calibrated_free_joint.toml", "--scenario", "configs/free_running.toml",
                  "--out", "z.csv")
    assert res.code == 0, res.err


def test_mission_default(run_cli, elsewhere):
    res = run_cli("mission", "--out", "m")
    assert res.code == 0, res.err
    assert (elsewhere / "m").is_dir() and any((elsewhere / "m").iterdir())


def test_validate_every_bundled_scenario_records_repository_names(run_cli, elsewhere):
    """The report names the bundled files as from the repository root, whatever the install."""
    res = run_cli("validate", "--solvers", "kernel", "--repeats", "1", "--out", "r")
    assert res.code == 0, res.err
    summary = (elsewhere / "r" / "paper_1mms" / "summary.json").read_text()
    assert '"configs/paper_1mms.toml"' in summary and '"reference_data/mb_1mms.csv"' in summary
    text = "".join(p.read_text() for p in (elsewhere / "r").rglob("*")
                   if p.suffix in (".md", ".json", ".csv", ".tex", ".html"))
    assert str(bundled_root()) not in text
