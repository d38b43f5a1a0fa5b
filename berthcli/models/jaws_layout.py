"""The free-running clamps' layouts (:mod:`berthcli.models.jaws`): the parameter vector and the
state, apart so that the model's pieces (:mod:`berthcli.models.grasp`) share them."""

from __future__ import annotations

from berthcli.models import extended as ext
from berthcli.models.params import layout_offsets

CLAMPS = ("sx", "dx")
# The parameter vector: the extended model's, then per clamp the jaw's levers at the grasp pose
# (gripper.py: closing direction, lever l, curl, mass, gamma, inertias about its centre of mass
# and hinge, hinge damping, preload F_pre, centre of mass, hinge axis, friction levers u and
# their turn u', u(s) = u + u' s); the bar's width w, the torsional friction mu_t (m; 0: no
# limit), the cone switch (grasp.py), the lock switch; derived M^-1
JAW_FIELDS = (("closing", 1), ("lever", 1), ("curl", 1), ("mass", 1), ("gamma", 3),
              ("inertia", 1), ("hinge_inertia", 1), ("damping", 1), ("preload", 1), ("com", 3),
              ("axis", 3), ("friction", 2), ("turn", 2))
_J = layout_offsets(JAW_FIELDS)
E, LEVER, CURL, MASS, GAMMA, IC, IH, CH, FPRE, CJ, AX, FRIC, TURN = (
    _J[n] for n, _ in JAW_FIELDS)
JAW_BLOCK = _J["size"]
_O = layout_offsets((("extended", ext.N_PARAMS), ("sx", JAW_BLOCK), ("dx", JAW_BLOCK),
                     ("width", 1), ("torsion", 1), ("cone", 1), ("lock", 1), ("minv", 64)))
JAW = (_O["sx"], _O["dx"])
WIDTH, TORSION, CONE, LOCK, MINV, N_PARAMS = (_O[n] for n in ("width", "torsion", "cone",
                                                              "lock", "minv", "size"))

N_STATE = ext.N_STATE + 7
S, SD, SIGMA = ext.N_STATE, ext.N_STATE + 2, ext.N_STATE + 4  # s_sx s_dx, their rates, sigma
