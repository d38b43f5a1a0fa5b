"""Count the outcomes of the reader fuzz per reader (issue 14's before/after figures).

    python benchmarks/fuzz_counts.py                  # the long run's numbers of cases
    python benchmarks/fuzz_counts.py --examples 100 --readers traces,metas --seed 1 --json

Runs the cases of tests/e2e/fuzz_harness.py (the strategies of tests/e2e/test_fuzz.py, generated
from ``--seed``, not shrunk) and prints, per reader, how many ended ok, as a clean error, a
computation error, an unclear error, a traceback, a hang or with a malformed input accepted,
with a few examples of each failure.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "e2e"))

from fuzz_harness import (  # noqa: E402
    ACCEPTED,
    DEFAULT_TIMEOUT,
    OUTCOMES,
    READERS,
    run_case,
    warm_up,
)
from hypothesis import HealthCheck, Phase, given, seed, settings  # noqa: E402
from test_fuzz import LONG_EXAMPLES  # noqa: E402


def count(reader: str, examples: int, rng_seed: int, timeout: float, long: bool):
    tally: Counter[str] = Counter()
    samples: dict[str, list[str]] = defaultdict(list)

    @seed(rng_seed)
    @settings(max_examples=examples, deadline=None, database=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(case=READERS[reader](long=long))
    def run(case):
        outcome = run_case(case, timeout=timeout)
        tally[outcome.kind] += 1
        if outcome.kind not in ACCEPTED and len(samples[outcome.kind]) < 5:
            samples[outcome.kind].append(f"{case!r} -> {outcome.detail[:300]}")

    run()
    return tally, samples


def show(runs: list[dict], labels: list[str]) -> None:
    """A markdown table: one row per reader and run."""
    head = ["reader", "run", "cases", *OUTCOMES]
    print("| " + " | ".join(head) + " |")
    print("| " + " | ".join(["---", "---"] + ["---:"] * (len(head) - 2)) + " |")
    for reader in runs[0]["counts"]:
        for run, label in zip(runs, labels, strict=True):
            row = run["counts"].get(reader)
            if row is not None:
                print("| " + " | ".join([reader, Path(label).stem, str(row["runs"])]
                                        + [str(row[k]) for k in OUTCOMES]) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", type=int, help="cases per reader (default: the long run's)")
    ap.add_argument("--readers", default=",".join(READERS))
    ap.add_argument("--seed", type=int, default=14)
    ap.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT,
                    help="s per case before it counts as a hang")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--show", nargs="+", metavar="JSON",
                    help="print the table of earlier --json runs (e.g. before and after) and exit")
    args = ap.parse_args()
    if args.show:
        show([json.loads(Path(f).read_text()) for f in args.show], args.show)
        return
    warm_up()
    table, examples = {}, {}
    for reader in args.readers.split(","):
        n = args.examples or LONG_EXAMPLES[reader]
        start = time.monotonic()
        tally, samples = count(reader, n, args.seed, args.timeout, long=args.examples is None)
        table[reader] = {k: tally.get(k, 0) for k in OUTCOMES} | {"runs": sum(tally.values())}
        examples[reader] = samples
        print(f"{reader}: {dict(tally)} in {time.monotonic() - start:.0f} s", file=sys.stderr)
    if args.json:
        print(json.dumps({"seed": args.seed, "counts": table, "examples": examples}, indent=1))
        return
    show([{"seed": args.seed, "counts": table}], ["this run"])
    for reader, samples in examples.items():
        for kind, items in samples.items():
            print(f"\n{reader}, {kind}:")
            for item in items:
                print(f"  - {item}")


if __name__ == "__main__":
    main()
