"""berth realtime --rt and --load (berthcli/scheduling.py): what the loop asks of the OS, given
back afterwards, refusals said in one line; the competing load started and stopped."""

from __future__ import annotations

import json
import os

import pytest
from conftest import assert_user_error

from berthcli import scheduling

PARAMS = ("--params", "configs/calibrated_free_joint.toml")
linux = pytest.mark.skipif(not hasattr(os, "sched_setscheduler"), reason="Linux scheduling")


@linux
def test_the_loop_gets_what_the_os_grants_and_gives_it_back():
    policy, affinity = os.sched_getscheduler(0), os.sched_getaffinity(0)
    with scheduling.realtime_process(priority=10) as granted:
        if granted.scheduler == "SCHED_FIFO 10":
            assert os.sched_getscheduler(0) == os.SCHED_FIFO
            assert os.sched_getparam(0).sched_priority == 10
        if granted.cpu is not None:
            assert os.sched_getaffinity(0) == {granted.cpu} and granted.cpu == max(affinity)
        # what was not granted is said, what was is not
        assert (granted.scheduler == "SCHED_OTHER") == any("SCHED_FIFO" in r
                                                            for r in granted.refused)
    assert os.sched_getscheduler(0) == policy and os.sched_getaffinity(0) == affinity


@linux
def test_a_refusal_is_one_line_and_the_run_goes_on(run_cli, monkeypatch):
    def refuse(*args):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    res = run_cli("realtime", *PARAMS, "--steps", "200", "--rt", "--json")
    assert res.code == 0, res.err
    lines = [line for line in res.err.splitlines() if "realtime --rt" in line]
    assert lines == ["berth: warning: realtime --rt: the OS refused SCHED_FIFO priority 80 ("
                     "Operation not permitted; needs CAP_SYS_NICE or `ulimit -r 80`); that part "
                     "runs as an ordinary process"], res.err
    out = json.loads(res.out)
    assert out["rt"]["scheduler"] == "SCHED_OTHER" and out["steps"] == 200


def test_the_load_runs_during_the_block_and_is_gone_after():
    with scheduling.cpu_load(2) as busy:
        assert len(busy) == 2 and all(p.poll() is None for p in busy)
    assert all(p.returncode is not None for p in busy)


@linux
def test_the_summary_says_how_the_loop_ran(run_cli):
    res = run_cli("realtime", *PARAMS, "--steps", "500", "--rt", "--priority", "20", "--load",
                  "1", "--json")
    assert res.code == 0, res.err
    out = json.loads(res.out)
    assert out["load_processes"] == 1
    assert set(out["rt"]) == {"scheduler", "cpu", "memory_locked", "refused"}
    text = run_cli("realtime", *PARAMS, "--steps", "500")
    assert "loop: an ordinary process (no --rt); competing load: 0 busy process(es)" in text.out


@pytest.mark.parametrize(("args", "message"), [
    (("--priority", "20"), "--priority: only with --rt"),
    (("--cpu", "0"), "--cpu: only with --rt"),
    (("--rt", "--priority", "0"), "--priority: must be >= 1"),
    (("--rt", "--priority", "100"), "--priority: must be <= 99"),
    (("--rt", "--cpu", "4095"), "--cpu: 4095 is not a CPU this process may run on"),
    (("--load", "65"), "--load: must be <= 64"),
])  # fmt: skip
def test_bad_options_are_refused(run_cli, args, message):
    assert_user_error(run_cli("realtime", *PARAMS, "--steps", "10", *args), message)
