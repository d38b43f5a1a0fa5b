"""The bundled data as package data (issue "Hostile input II" item 3): configs/ and
reference_data/ are read through importlib.resources, the same names whether berth is installed
from a wheel or editable, and pyproject.toml ships every file the commands read. The tests
marked "installed" run on the installed wheel in .ci/run too."""

from __future__ import annotations

import importlib.resources
import tomllib
import zipfile
from pathlib import Path

import pytest

import berthcli
from berthcli.io.config import bundled, display_path, find_config, load_scenario
from berthcli.io.paths import BUNDLED_PACKAGES, bundled_name, bundled_root, find_input

ROOT = Path(__file__).resolve().parents[2]
SETUPTOOLS = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


@pytest.fixture
def fresh_root():
    """bundled_root() found again (it is cached), before the test and after it."""
    bundled_root.cache_clear()
    yield
    bundled_root.cache_clear()


@pytest.mark.installed
def test_bundled_resolves_through_importlib_resources():
    path = bundled("configs/paper_1mms.toml")
    via = importlib.resources.files("berthcli._bundled.configs") / "paper_1mms.toml"
    assert isinstance(via, Path) and path == via.resolve() and path.is_file()
    trace = bundled("reference_data/mb_1mms.csv")
    assert trace == (importlib.resources.files("berthcli._bundled.reference_data")
                     / "mb_1mms.csv").resolve()
    assert trace.is_file() and bundled("configs/maps/adams_tab.toml").is_file()
    # the two folders side by side, as the scenarios' "../reference_data/..." need
    assert path.parent.parent == trace.parent.parent == bundled_root()
    # the checkout (editable) or the package's own folder (a wheel): nowhere else
    package = Path(berthcli.__file__).resolve().parent
    assert bundled_root() in (package / "_bundled", package.parent)


@pytest.mark.installed
def test_the_scenarios_relative_references_resolve_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sc = load_scenario()
    assert sc.path == bundled("configs/paper_1mms.toml")
    assert sc.trace == bundled("reference_data/mb_1mms.csv") and sc.trace.is_file()
    assert sc.params == bundled("configs/calibrated_1mms.toml") and sc.params.is_file()
    assert all(p.is_file() for p in sc.params_extended)
    assert find_config("configs/paper_3mms.toml") == bundled("configs/paper_3mms.toml")
    long = "reference_data/mb_3mms_long.csv"
    assert find_input(long) == bundled(long)
    assert find_input("configs/nope.toml") == Path("configs/nope.toml")  # the reader says missing


@pytest.mark.installed
def test_bundled_files_are_recorded_by_their_repository_names(tmp_path, monkeypatch):
    """Reports and metas say "configs/paper_1mms.toml" wherever berth is installed, as they do
    when run from the repository root (never a site-packages path)."""
    monkeypatch.chdir(tmp_path)
    assert display_path(bundled("configs/paper_1mms.toml")) == "configs/paper_1mms.toml"
    assert display_path(bundled("configs/maps/adams_tab.toml")) == "configs/maps/adams_tab.toml"
    as_written = bundled("configs/paper_1mms.toml").parent / "../reference_data/mb_1mms.csv"
    assert display_path(as_written) == "reference_data/mb_1mms.csv"
    assert display_path(tmp_path / "runs" / "a.csv") == "runs/a.csv"  # other files as before
    assert bundled_name(tmp_path / "configs" / "paper_1mms.toml") is None


@pytest.mark.parametrize("name", ["docs/cli.md", "configs", "configs/../pyproject.toml",
                                  "/configs/paper_1mms.toml", "paper_1mms.toml"])
def test_bundled_names_only_bundled_files(name):
    with pytest.raises(ValueError, match="not a bundled file"):
        bundled(name)


def test_a_loader_without_real_files_gets_an_extracted_copy(tmp_path, monkeypatch, fresh_root):
    """A loader that serves the data from elsewhere than files (a zip): both folders are copied
    out once, side by side, so the scenarios' relative references still hold."""
    archive = tmp_path / "bundled.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        for folder in BUNDLED_PACKAGES:
            for f in sorted((ROOT / folder).rglob("*")):
                if f.is_file() and "__pycache__" not in f.parts:
                    zf.write(f, f.relative_to(ROOT).as_posix())
    zipped = zipfile.ZipFile(archive)
    folders = {package: zipfile.Path(zipped, f"{folder}/")
               for folder, package in BUNDLED_PACKAGES.items()}
    monkeypatch.setattr(importlib.resources, "files", folders.__getitem__)
    root = bundled_root()
    assert root != ROOT and root.name.startswith("berth-bundled-")
    sc = load_scenario(bundled("configs/paper_1mms.toml"))
    assert sc.trace == root / "reference_data" / "mb_1mms.csv" and sc.trace.is_file()
    assert (root / "configs" / "maps" / "adams_tab.toml").read_bytes() == (
        ROOT / "configs" / "maps" / "adams_tab.toml").read_bytes()
    assert display_path(sc.trace) == "reference_data/mb_1mms.csv"
    assert not (root / "configs" / "__init__.py").exists()


# --------------------------------------------------------------------------------------------
# pyproject.toml
# --------------------------------------------------------------------------------------------
def test_pyproject_lists_every_package():
    """The packages are listed (package-dir maps the data in, which discovery cannot see): a
    new subpackage of berthcli/ left out of the list would be missing from the wheel."""
    found = {".".join(p.parent.relative_to(ROOT).parts)
             for p in (ROOT / "berthcli").rglob("__init__.py")}
    mapped = SETUPTOOLS["package-dir"]
    assert mapped == {package: folder for folder, package in BUNDLED_PACKAGES.items()}
    assert all((ROOT / folder / "__init__.py").is_file() for folder in mapped.values())
    # folders of data without Python, listed so that setuptools ships them without a warning
    data = {"berthcli.fmu.src", "berthcli._bundled.configs.maps"}
    assert (ROOT / "berthcli/fmu/src").is_dir() and (ROOT / "configs/maps").is_dir()
    assert sorted(SETUPTOOLS["packages"]) == sorted(found | set(mapped) | data)


def test_package_data_ships_every_bundled_file_but_the_figures():
    """Every file of configs/ and reference_data/ goes into the wheel except the convergence
    figures beside the calibrations (validate re-plots the histories; nothing reads them)."""
    for package, folder in SETUPTOOLS["package-dir"].items():
        base = ROOT / folder
        shipped = {p for name, globs in SETUPTOOLS["package-data"].items()
                   if name == package or name.startswith(package + ".")
                   for glob in globs
                   for p in base.joinpath(*name[len(package):].split(".")[1:]).glob(glob)}
        present = {p for p in base.rglob("*") if p.is_file() and "__pycache__" not in p.parts
                   and p.name != "__init__.py"}
        assert {p.name for p in present - shipped} == {
            p.name for p in present if p.suffix == ".png"}, folder
        assert shipped <= present

