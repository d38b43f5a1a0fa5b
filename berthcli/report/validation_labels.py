"""What the validation report calls things: which trace an evaluation ran on and its kind
(in-sample, hold-out, blind), the sources of the clamp forces, the paper's figure numbers, and
how numbers and paths are shown (docs/validation.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from berthcli.io.config import display_path
from berthcli.io.traces import Trace
from berthcli.report.escape import (
    md_code,
    md_text,
)
from berthcli.report.tables import fixed
from berthcli.validate import (
    SOURCES,
    Evaluation,
    Validation,
)

# The paper's figures for its two cases, for captions ("cf. paper Fig. 4").
PAPER_FIGURES = {
    "paper_1mms": {"chaser": 4, "target": 5, "ee": 6, "forces": "7-8"},
    "paper_3mms": {"chaser": 9, "target": 10, "ee": 11, "forces": "12-13"},
}


BODY_NAMES = {"chaser": "chaser", "target": "target", "ee": "end-effector"}


R2 = fixed(4)


SOURCE_LABEL = {"trace": "trace-driven", "model": "free-running"}


def trace_at(v: Validation, index: int) -> Trace:
    """The reference (0) or hold-out ``index - 1``."""
    return v.reference if index == 0 else v.holdouts[index - 1]


def trace_label(v: Validation, e: Evaluation) -> str:
    """"in-sample mb_1mms", "hold-out mb_3mms": the trace of a row and what it is for the
    row's model (two traces can both be in-sample, for a joint calibration)."""
    return f"{e.kind} {trace_stem(trace_at(v, e.index))}"


def holdout_label(trace: Trace) -> str:
    """"hold-out mb_3mms" or "blind hold-out mb_blind_2mms" (the case no choice has seen)."""
    stem = Path(trace.path).stem if trace.path is not None else "trace"
    return f"{'blind ' if is_blind_trace(trace) else ''}hold-out {stem}"


def is_blind_trace(trace: Trace) -> bool:
    from berthcli.validate import is_blind

    return is_blind(trace)


def trace_stem(trace: Trace) -> str:
    return Path(trace.path).stem if trace.path is not None else "trace"


def eval_rows(v: Validation, sources: bool = True):
    """(result, evaluation) in report order: model, then source (its own first), then trace."""
    for res in v.results:
        order = [res.model.penetration] + [s for s in SOURCES if s != res.model.penetration]
        for pen in order if sources else [res.model.penetration]:
            for e in sorted((e for e in res.evaluations if e.penetration == pen),
                            key=lambda e: e.index):
                yield res, e


def trace_note(v: Validation) -> str:
    note = f"reference: {code_path(v.reference.path)}"
    for trace in v.holdouts:
        note += f"; {md_text(holdout_label(trace))}: {code_path(trace.path)}"
    note += (". A trace is in-sample for a model when its parameter file's calibration record "
             "lists it (or its long version, the same run) by sha256, a hold-out otherwise")
    if any(is_blind_trace(t) for t in v.holdouts):
        note += (". The blind case was generated after every modelling and calibration choice "
                 "and never used to make one; the other hold-out is not blind (choices were "
                 "made looking at it)")
    return note


SOURCE_NOTE = ("Sources of the clamp forces: trace-driven, eq. (2) on the reference's own "
               "penetrations (the paper's arrangement); free-running, the jaws as hinged bodies, "
               "nothing read from the trace after its first sample (docs/models.md).")


def none_if_nan(x: float) -> float | None:
    return None if not np.isfinite(x) else float(x)


def shown_path(path: Path | str | None) -> str:
    return display_path(path) if path is not None else "(in memory)"


def code_path(path: Path | str | None) -> str:
    """A path in the report's Markdown: a code span (user text: any character)."""
    return md_code(shown_path(path))


def file_key(key: str) -> str:
    """A model's key in a file name (the key holds trace stems from a parameter file)."""
    from berthcli.io.targets import safe_name

    return safe_name(key, "model")


def in_sample(e: Evaluation, before: str = ", ", after: str = "") -> str:
    return f"{before}in-sample{after}" if e.kind == "in-sample" else ""


def holdout_kind(trace: Trace) -> str:
    return "blind hold-out" if is_blind_trace(trace) else "hold-out"
