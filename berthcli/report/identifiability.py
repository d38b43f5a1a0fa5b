"""The identifiability verdict of ``berth identify`` and ``calibrate --identifiability`` as a
Markdown table (the evidence is :mod:`berthcli.fit.identifiability`'s)."""

from __future__ import annotations

from typing import Any

from berthcli.report.escape import md_cell, md_text


def markdown(result: dict[str, Any], title: str) -> str:
    """The verdict table: value, 95 % interval, profile Δχ², spread, identified."""
    lines = [f"**{title}**", "",
             "| parameter | value | 95 % interval | Δχ² at ×½ | Δχ² at ×2 | multi-start spread "
             "| identified |", "| --- | ---: | ---: | ---: | ---: | ---: | --- |"]
    for p in result["parameters"]:
        prof = p["profile"]
        interval = (f"{p['ci95'][0]:.3g} – {p['ci95'][1]:.3g}" if p["ci95"] else "unbounded")
        verdict = "yes" if p["identified"] else "no: " + "; ".join(p["reasons"])
        lines.append(f"| {md_cell(md_text(p['name']))} | {p['value']:.4g} "
                     f"{md_cell(md_text(p['unit']))} | {interval} | "
                     f"{prof['x0.5']['delta_chi2']:.3g} | {prof['x2']['delta_chi2']:.3g} | "
                     f"×{p['multistart']['spread']:.3g} | {verdict} |")
    lines += ["", f"- noise model: {result['noise_model']}; χ² at the optimum "
              f"{result['chi2_min']:.4g}; condition number of the Fisher information "
              + (f"{result['condition_number']:.3g}" if result["condition_number"] is not None
                 else "infinite (singular)") + "; flattest direction "
              + ", ".join(f"{md_text(k)} {v:+.2f}"
                          for k, v in result["flattest_direction"].items())]
    moved = moved_parameters(result)
    if moved:
        lines.append(f"- **the optimum moved**: the values above are the parameter file's "
                     f"re-fitted on these traces (χ² {result['chi2_start']:.4g} at the file's "
                     f"values, {result['chi2_min']:.4g} here); changed by more than "
                     f"{MOVED:.0%}: " + ", ".join(
                         f"{md_text(name)} {a:.4g} → {b:.4g}" for name, a, b in moved))
    return "\n".join(lines) + "\n"


MOVED = 0.01  # relative change of a parameter from the file's value that is reported


def moved_parameters(result: dict[str, Any]) -> list[tuple[str, float, float]]:
    """(name, the file's value, the optimum's) of each parameter that moved by > MOVED."""
    start = result.get("start", {})
    return [(p["name"], start[p["name"]], p["value"]) for p in result["parameters"]
            if p["name"] in start and abs(p["value"] - start[p["name"]])
            > MOVED * abs(start[p["name"]])]
