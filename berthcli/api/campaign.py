"""``berth campaign``: generate multibody cases over a design (the single or the cooperative
reference) and score the LPM across them."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from berthcli.api.common import PathLike, as_path, bounded

if TYPE_CHECKING:

    from berthcli.campaign.envelope import Envelope
    from berthcli.campaign.generate import GenerateRun


@bounded("kernels", "generating the campaign")
def campaign_generate(
    campaign: PathLike, out: PathLike, *, workers: int | None = None,
    scheduler: str | None = None, log: Callable[[str], None] | None = None,
) -> GenerateRun:
    """The multibody reference of every unfinished case of a campaign TOML, on Dask (a local
    cluster of ``workers`` processes, or the cluster at ``scheduler``); returns a
    :class:`berthcli.campaign.generate.GenerateRun`. Failed cases are recorded, not raised."""
    from berthcli.campaign.generate import generate

    return generate(Path(campaign), Path(out), workers=workers, scheduler=scheduler, log=log)


@bounded("reports", "validating the campaign")
def campaign_validate(
    folder: PathLike, *, params: PathLike | None = None, scenario: PathLike | None = None,
) -> Envelope:
    """Score a parameter file (default: the scenario's shipped ones) on every finished case of
    a campaign folder, both clamp force sources; a cooperative campaign with the composed LPM
    of ``scenario`` (a cooperative LPM scenario, required). Returns a
    :class:`berthcli.campaign.envelope.Envelope` (``berthcli.report.envelope`` writes it)."""
    from berthcli.campaign.coop_envelope import evaluate_campaign

    return evaluate_campaign(Path(folder), params=as_path(params), scenario=as_path(scenario))
