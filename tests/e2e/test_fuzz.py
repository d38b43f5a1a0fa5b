"""Hypothesis fuzz of every reader (issue 14): traces, meta sidecars, scenarios, parameter files,
import maps and sources, missions and command-line option values.

Each case mutates a bundled file (or an option value) and runs one ``berth`` command in a forked
child with a timeout; it must succeed with valid output (what was read is what the file says)
or fail with one clean line naming the culprit (tests/e2e/fuzz_harness.py). A few hundred cases run
by default; ``pytest -m fuzz_long tests/e2e/test_fuzz.py`` runs thousands, and only it draws finite
values of extreme size (arm damping 1e12, a mass of 1e-9 kg), which are valid input but can
hang the solvers until they get a work budget (issue 14 item 4).
"""

from __future__ import annotations

import pytest
from fuzz_harness import ACCEPTED, READERS, run_case, warm_up
from hypothesis import HealthCheck, given, settings

DEFAULT_EXAMPLES = {"traces": 80, "metas": 50, "scenario": 50, "params": 40, "maps": 70,
                    "mission": 20, "cli": 70}  # fmt: skip
LONG_EXAMPLES = {"traces": 1500, "metas": 800, "scenario": 800, "params": 500, "maps": 800,
                 "mission": 200, "cli": 800}  # fmt: skip


@pytest.fixture(scope="module", autouse=True)
def _warm_kernels():
    warm_up()


def fuzz(reader: str, examples: int, long: bool) -> None:
    @settings(max_examples=examples, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(case=READERS[reader](long=long))
    def run(case):
        outcome = run_case(case)
        assert outcome.kind in ACCEPTED, f"{case!r}\n{outcome}"

    run()


@pytest.mark.parametrize("reader", sorted(DEFAULT_EXAMPLES))
def test_fuzz(reader):
    fuzz(reader, DEFAULT_EXAMPLES[reader], long=False)


@pytest.mark.fuzz_long
@pytest.mark.parametrize("reader", sorted(LONG_EXAMPLES))
def test_fuzz_long(reader):
    fuzz(reader, LONG_EXAMPLES[reader], long=True)
