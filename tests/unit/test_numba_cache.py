"""The compiled-kernel cache never runs stale machine code after an edit to the numerics."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# slip friction on a moving end-effector: ee y acceleration from lpm.rhs, which calls
# friction.friction_force (another file) through numba
PROBE = """
import numpy as np
from berthcli.models.paper import rhs
from berthcli.models.params import LPMParams, SLIP
p = LPMParams.of(1500.0, 500.0, 14.0, (1e5,) * 3, (1e3,) * 3, 3e7, 2.0, 3e7, 2.0).as_array()
y = np.zeros(18)
y[16] = 1e-3
dy = np.empty(18)
rhs(y, p, SLIP, 300.0, dy)
print(float(dy[16]))
"""


def run_probe(package_root: Path, cache: Path) -> float:
    env = dict(os.environ, PYTHONPATH=str(package_root), BERTH_CACHE_DIR=str(cache))
    done = subprocess.run([sys.executable, "-c", PROBE], env=env, cwd=package_root,
                          capture_output=True, text=True, check=True)
    return float(done.stdout)


def test_an_edit_to_a_callee_in_another_file_changes_the_compiled_output(tmp_path):
    """Doubling the slip friction in models/friction.py once left the kernel's output
    bit-identical until the numba cache was deleted by hand."""
    copy = tmp_path / "pkg"
    shutil.copytree(ROOT / "berthcli", copy / "berthcli",
                    ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "cache"
    before = run_probe(copy, cache)
    assert run_probe(copy, cache) == before  # served from the cache, same numbers
    assert (cache / "numba").is_dir() and any((cache / "numba").rglob("*.nbi"))
    friction = copy / "berthcli/models/friction.py"
    text = friction.read_text()
    assert "scale = -mu_d * n_total / math.sqrt(s2)" in text
    friction.write_text(text.replace("scale = -mu_d * n_total / math.sqrt(s2)",
                                     "scale = -2.0 * mu_d * n_total / math.sqrt(s2)"))
    after = run_probe(copy, cache)
    # (arm damper -1 N + slip friction -mu_d N = -90 N) on the 14 kg ee, then with 2 mu_d N
    assert abs(before - (-1.0 - 90.0) / 14.0) < 1e-12
    assert abs(after - (-1.0 - 180.0) / 14.0) < 1e-12


# every kernel a factory compiles per model, one signature each
FACTORY_PROBE = """
import numpy as np
from berthcli.integrate import driver, fixed
driver.compile_kernel("paper")
one, batch = driver.kernel("paper")
kernels = {"simulate_one": one, "simulate_batch": batch}
from berthcli import api
prob = api.free_running(trace="reference_data/mb_1mms.csv", model="extended",
                        params="configs/calibrated_free_joint.toml").setup.problem
fixed.run(prob.p, prob.y0, prob.t[:3], 1e-3, 1, model=prob.model)
fs = fixed.scheme(prob.model)
kernels["run_fixed"] = fs.run_fixed
for name, k in kernels.items():
    print(name, sum(k.stats.cache_hits.values()), sum(k.stats.cache_misses.values()))
"""


def test_a_new_process_loads_the_factory_built_kernels_from_the_cache():
    """numba keyed a closure on its pickled cells, whose compiled functions carry a
    per-process uuid: every process compiled the drivers again (~18 s per command) and added
    another copy to the cache."""
    for _ in range(2):  # the first may compile; the second must find everything
        done = subprocess.run([sys.executable, "-c", FACTORY_PROBE], cwd=ROOT,
                              capture_output=True, text=True, check=True)
    counts = {line.split()[0]: tuple(map(int, line.split()[1:]))
              for line in done.stdout.splitlines()}
    assert set(counts) == {"simulate_one", "simulate_batch", "run_fixed"}
    assert all(hits >= 1 and misses == 0 for hits, misses in counts.values()), counts


# a single run (berth simulate's default: the paper model on its bundled trace), then a
# calibration's warm-up: which of the paper driver's two entries each compiled or loaded
ONE_RUN_PROBE = """
import numpy as np
from berthcli import api
from berthcli.integrate import driver, solvers
api.simulate(solver="kernel")
one, batch = driver.kernel("paper")
print(len(one.signatures), len(batch.signatures))
solvers.warm_up("kernel", solvers.Problem(*[np.zeros(1)] * 6), batch=True)
print(len(one.signatures), len(batch.signatures))
"""


def test_a_single_run_does_not_compile_the_batch_until_a_calibration_asks():
    """Every timed run warmed up the batch driver too (a third of the one run's compile time
    again, cold) though only a calibration's swarm runs it."""
    done = subprocess.run([sys.executable, "-c", ONE_RUN_PROBE], cwd=ROOT, capture_output=True,
                          text=True, check=True)
    assert done.stdout.splitlines() == ["1 0", "1 1"]


def test_cache_folders_of_other_sources_are_removed_once_unused_for_30_days(tmp_path):
    """Every edit or upgrade selects a new folder; the old ones (up to 617 MB each, filled by
    the closure bug above) were never removed."""
    import time

    base = tmp_path / "numba"
    old, recent, other = base / "0123456789abcdef", base / "fedcba9876543210", base / "mine"
    for folder in (old, recent, other):
        (folder / "integrate_x").mkdir(parents=True)
    now = time.time()
    for folder, days in ((old, 31), (recent, 29), (other, 400)):
        os.utime(folder, (now - days * 86400, now - days * 86400))
    env = dict(os.environ, BERTH_CACHE_DIR=str(tmp_path))
    subprocess.run([sys.executable, "-c", "import berthcli.models"], env=env, cwd=ROOT,
                   check=True)
    assert sorted(p.name for p in base.iterdir()) == ["fedcba9876543210", "mine"]
    assert recent.stat().st_mtime < now - 28 * 86400  # another version's folder: not touched
