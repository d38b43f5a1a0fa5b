"""A wheel, what ``pip install .`` or ``pip install berth`` installs, ships the bundled data
(issue "Hostile input II" item 3: ``berth simulate`` from any folder looked for
``site-packages/configs/paper_1mms.toml``).

The wheel is built from a copy of the sources (no build/ left in the checkout), without build
isolation (this environment's setuptools, from the test extra: no index needed), installed with
``pip --target`` (no dependencies: this environment has them) and run from a folder outside the
checkout with only that install of berthcli importable. About 20 s, most of it numba compiling
the kernel for the new location. ``.ci/run`` also installs the wheel with its dependencies into
a fresh environment and runs the bundled commands and tests/e2e/test_installed_layout.py there.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SOURCES = ("pyproject.toml", "README.md", "berthcli", "configs", "reference_data")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    src.mkdir()
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(ROOT / name, src / name)
    done = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation",
         "--wheel-dir", str(tmp / "dist"), str(src)],
        capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    (built,) = (tmp / "dist").glob("berth-*.whl")
    return built


def test_the_wheel_holds_the_bundled_data_and_nothing_unread(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for relative in ("configs/paper_1mms.toml", "configs/paper_3mms.toml",
                     "configs/blind_2mms.toml", "configs/mission_leo.toml",
                     "configs/campaign_envelope.toml", "configs/calibrated_1mms.toml",
                     "configs/calibrated_1mms.history.csv", "configs/maps/adams_tab.toml",
                     "reference_data/mb_1mms.csv", "reference_data/mb_1mms.meta.json",
                     "reference_data/mb_3mms_long.csv", "reference_data/mb_blind_2mms_long.csv"):
        assert f"berthcli/_bundled/{relative}" in names, relative
    for relative in ("multibody/berthing.xml", "pyswarms_logging.yaml", "fmu/src/berth_fmu.c",
                     "fmu/src/berth_model.h"):
        assert f"berthcli/{relative}" in names, relative
    assert not [n for n in names if n.endswith(".png")]  # the convergence figures: not read
    assert not [n for n in names if not n.startswith(("berthcli/", "berth-"))]  # no tests/...


def test_berth_simulate_runs_from_any_folder_with_the_installed_wheel(wheel, tmp_path):
    site = tmp_path / "site"
    done = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                           "--target", str(site), str(wheel)], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site), "BERTH_CACHE_DIR": str(tmp_path / "cache")}

    def berth(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "berthcli", *args], cwd=work, env=env,
                              capture_output=True, text=True)

    run = berth("simulate", "--out", "x.csv")
    assert run.returncode == 0, run.stderr
    meta = json.loads((work / "x.meta.json").read_text())
    assert meta["scenario"] == "configs/paper_1mms.toml"  # as from the repository root
    where = subprocess.run(
        [sys.executable, "-c", "import berthcli; from berthcli.io.config import bundled; "
         "print(berthcli.__file__); print(bundled('configs/paper_1mms.toml'))"],
        cwd=work, env=env, capture_output=True, text=True, check=True).stdout.split()
    assert where == [str(site / "berthcli" / "__init__.py"),
                     str(site / "berthcli" / "_bundled" / "configs" / "paper_1mms.toml")]

    run = berth("simulate", "--scenario", "configs/paper_3mms.toml", "--out", "y.csv")
    assert run.returncode == 0, run.stderr
    assert json.loads((work / "y.meta.json").read_text())["scenario"] == "configs/paper_3mms.toml"
    assert str(site) not in (work / "x.meta.json").read_text() + run.stdout + run.stderr
