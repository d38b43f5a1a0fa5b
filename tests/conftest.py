"""Shared test helpers: run the CLI in-process and capture its streams and exit code."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import pytest

from berthcli.cli import main
from berthcli.fit.pso import LOGGING_CONFIG

# A test that imports pyswarms itself (outside berth's optimizer set-up) would otherwise let
# pyswarms attach a ./report.log file handler to the root logger: every later log line (Dask's)
# then lands in the checkout's report.log, and `pytest` leaves `git status` dirty.
os.environ.setdefault("LOG_CFG", str(LOGGING_CONFIG))


OPT_IN = {  # markers whose tests run only when selected (-m NAME); .ci/run selects them
    "fuzz_long": "long fuzz: select it with -m fuzz_long",
    "remake": "a long-window calibration remade (minutes): select it with -m remake",
    "kill9": "a report swap killed and re-run many times (a minute): select it with -m kill9",
}


def pytest_collection_modifyitems(config, items):
    """The tests of an :data:`OPT_IN` marker run only when it is selected, e.g. ``-m remake``."""
    chosen = config.getoption("markexpr") or ""
    for marker, why in OPT_IN.items():
        if marker in chosen:
            continue
        skip = pytest.mark.skip(reason=why)
        for item in items:
            if marker in item.keywords:
                item.add_marker(skip)


@dataclass
class CliResult:
    code: int
    out: str
    err: str


@pytest.fixture
def run_cli(capsys):
    """``run_cli("import", "a.csv", "--out", "b.csv")`` -> CliResult(code, out, err)."""

    def run(*args: str) -> CliResult:
        capsys.readouterr()
        try:
            main([str(a) for a in args])
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        captured = capsys.readouterr()
        return CliResult(code, captured.out, captured.err)

    return run


def assert_user_error(result: CliResult, *fragments: str) -> None:
    """Exit code 2, exactly one line on stderr, no traceback, naming every fragment."""
    assert result.code == 2, (result.code, result.err)
    lines = result.err.strip().splitlines()
    assert len(lines) == 1, result.err
    assert "Traceback" not in result.err
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


STAND_INS = {"paper": "calibrated_1mms.toml", "extended": "calibrated_extended_joint.toml"}


@pytest.fixture(scope="session")
def free_params(tmp_path_factory):
    """One free-running parameter file per model ({model: path}): a shipped calibration on the
    bundled model's traces (reference_data/mb_*, not the foreign model's) whose [calibration]
    records penetration = "model", else the model's trace-calibrated file with its record
    dropped (a file without a record runs with any source)."""
    import tomllib

    configs = Path(__file__).resolve().parents[1] / "configs"
    found = {}
    for path in sorted(configs.glob("calibrated*.toml")):
        record = tomllib.loads(path.read_text()).get("calibration", {})
        traces = [Path(t).name for t in record.get("traces", [])]
        bundled = bool(traces) and all(t.startswith("mb_") for t in traces)
        if bundled and record.get("penetration") == "model" and record.get("model") in STAND_INS:
            found.setdefault(record["model"], path)
    folder = tmp_path_factory.mktemp("free_params")
    for model, name in STAND_INS.items():
        if model not in found:
            stand_in = folder / f"standin_{model}.toml"
            stand_in.write_text((configs / name).read_text().split("[calibration]")[0])
            found[model] = stand_in
    return found


ROOT = Path(__file__).resolve().parents[1]


def rigid_pads_scenario(path: Path) -> Path:
    """configs/free_running.toml with ``[contact] pads = "rigid"``, written to ``path`` with the
    files it names by absolute path."""
    path.write_text((ROOT / "configs/free_running.toml").read_text()
                    .replace('penetration = "model"', 'penetration = "model"\npads = "rigid"')
                    .replace('"../', f'"{ROOT}/'))
    return path


def rebuilt_from_every_source(fmu: Path, folder: Path) -> tuple[Path, list[str], list[str]]:
    """``fmu`` with its binary rebuilt as a rig's toolchain that compiles every .c file in
    sources/ would: the system cc, berth's flags, all of sources/*.c into one shared object
    that must resolve every symbol (-Wl,-z,defs). Returns (the rebuilt FMU, the .c files
    compiled, the SourceFiles modelDescription.xml names)."""
    import subprocess
    import xml.etree.ElementTree as ET
    import zipfile

    from berthcli.fmu import export

    unzipped = folder / "unzipped"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzipped)
    description = ET.parse(unzipped / "modelDescription.xml").getroot()
    identifier = description.find("CoSimulation").get("modelIdentifier")
    declared = sorted(f.get("name") for f in description.iter("File"))
    compiled = sorted((unzipped / "sources").glob("*.c"))
    binary = unzipped / "binaries" / export.PLATFORM / f"{identifier}.so"
    binary.unlink()
    subprocess.run([export.compiler(), *export.CFLAGS, "-Wl,-z,defs", f"-I{unzipped / 'sources'}",
                    *map(str, compiled), "-o", str(binary), "-lm"], check=True)
    rebuilt = folder / "rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as zf:
        for path in sorted(unzipped.rglob("*")):
            if path.is_file():
                zf.write(path, path.relative_to(unzipped).as_posix())
    return rebuilt, [p.name for p in compiled], declared


def explicit_free_running(path: Path, jaws: str, params_extended: str | None = None) -> Path:
    """configs/free_running.toml written to ``path`` with its [geometry] written out as a user
    without an MJCF would (the bundled MJCF's values at arm_centre), ``jaws`` (TOML text) as
    its [geometry.jaws], a diagonal arm, the files it names by absolute path, and
    ``params_extended`` (a path) the extended calibration it validates (None: none)."""
    from berthcli.io.config import load_scenario

    g = load_scenario(ROOT / "configs/free_running.toml").geometry
    vec = lambda v: "[" + ", ".join(repr(float(x)) for x in v) + "]"  # noqa: E731
    text = (ROOT / "configs/free_running.toml").read_text()
    head = text[:text.index("[geometry]")].replace('"../reference_data', f'"{ROOT}/reference_data')
    head = head.replace('params = "calibrated_1mms.toml"',
                        f'params = "{ROOT}/configs/calibrated_1mms.toml"')
    head = head.replace('params_extended = ["calibrated_free_joint.toml"]',
                        "" if params_extended is None else
                        f'params_extended = ["{params_extended}"]')
    geometry = "\n".join([
        "[geometry]", *(f"{k} = {vec(getattr(g, k))}" for k in (
            "inertia_chaser", "inertia_target", "inertia_ee", "b1", "a3", "r3", "r2")),
        jaws, "[extended]", "K_t = [1.0e5, 1.0e5, 1.0e5]", "C_t = [1.0e2, 1.0e2, 1.0e2]",
        "K_r = [1.0e3, 1.0e3, 1.0e3]", "C_r = [1.0e1, 1.0e1, 1.0e1]", "",
        "[extended.bounds]", "K_t = [1.0e2, 1.0e7]", "C_t = [1.0e-1, 1.0e5]",
        "K_r = [1.0e0, 1.0e6]", "C_r = [1.0e-2, 1.0e4]", ""])
    path.write_text(head + geometry)
    return path


def assert_bundle_is_reference(bundle, p, aux, system, y, tau: float) -> None:
    """The compiled composition's right-hand side and first switch function at ``y`` are the
    reference form's (``system``: an AssembledSystem) in every pair of modes (codes 0-8), to
    1e-12; v0 of every grasp from the step's start at y."""
    import numpy as np

    bundle.velocity(y, p, aux, 0.0)  # the step's start: v0 of every grasp
    v0 = system.anchor(0.0, y)
    for code in range(9):
        dy = np.empty(y.size)
        bundle.rhs(y, p, aux, code, tau, 0.0, 0.0, dy)
        ref = system.rhs(tau, y, code)
        np.testing.assert_allclose(dy, ref, rtol=1e-12, atol=1e-13 * np.abs(ref).max())
        g = bundle.switches(code, y, p, aux, tau, 0.0, 0.0, 0.0, 0.0, 0.0)[0]
        assert g == pytest.approx(system.switch(tau, y, code, v0)[0], rel=1e-12)
