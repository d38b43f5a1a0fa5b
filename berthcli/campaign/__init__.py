"""Campaigns over the operating envelope (docs/cli.md, "berth campaign").

:mod:`.design` reads a campaign TOML and draws its cases (grid, Latin hypercube or Sobol,
seeded); :mod:`.engine` runs work on Dask (a local cluster of single-threaded worker processes,
or an existing scheduler); :mod:`.generate` runs the multibody reference of every case and keeps
the campaign folder (traces and ``manifest.csv``); :mod:`.envelope` scores a parameter file on
every case and writes the envelope report; :mod:`.coop` and :mod:`.coop_envelope` do the same
for the cooperative reference (two servicers on one target, ``reference = "cooperative"``).

Importing this package imports neither dask nor MuJoCo; the submodules that need them do.
"""
