"""Multibody reference traces from MuJoCo (reference_data/README.md; optional extra ``multibody``).

``berthing.xml`` is the static scene (chaser, compliant 6-joint arm, gripper with two
constant-torque jaws, target with its grapple bar); :mod:`berthcli.multibody.model` loads it and
applies a scenario's contact law and approach velocities; :mod:`berthcli.multibody.generate` runs
it with :func:`mujoco.rollout.rollout`, checks the run and writes canonical traces.
:mod:`berthcli.io.model_spec` describes a model by its names and conventions: the bundled one,
``foreign.xml`` (a second model built to other conventions) or a user's MJCF.

Importing this package does not import mujoco; the submodules do.
"""

from __future__ import annotations

from berthcli.io.model_spec import MODEL_XML

INSTALL_HINT = 'pip install -e ".[multibody]"'

__all__ = ["INSTALL_HINT", "MODEL_XML"]
