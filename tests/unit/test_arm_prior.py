"""The matrix arm without our MJCF: [extended] K0, C0 at the action point a user states, moved
to the centre of compliance (action_point), and [geometry] arm_site = "centre" for an MJCF
(docs/formats.md, docs/models.md "Where the arm acts")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from berthcli.errors import BerthError
from berthcli.io.config import load_scenario
from berthcli.models import arm_matrix as am
from berthcli.models.params import CENTRE
from berthcli.multibody import MODEL_XML
from berthcli.multibody.geometry import read_geometry

ROOT = Path(__file__).resolve().parents[2]
PAPER = ((ROOT / "configs/paper_1mms.toml").read_text()
         .replace('"../reference_data', f'"{ROOT}/reference_data')
         .replace('"calibrated', f'"{ROOT}/configs/calibrated'))

def load(tmp_path: Path, text: str):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return load_scenario(path)


def test_arm_site_centre_is_the_bundled_arm_centre_to_its_rounding():
    """The computed centre of the MJCF's chain is the site arm_centre (written to 0.1 mm) to
    5e-5 m, and the matrices there agree to that shift."""
    site = read_geometry(MODEL_XML, arm_site="arm_centre")
    centre = read_geometry(MODEL_XML, arm_site=CENTRE)
    offset = np.subtract(centre.a3, site.a3)
    np.testing.assert_array_equal(offset, np.subtract(centre.b1, site.b1))
    assert 1e-6 < np.abs(offset).max() <= 5e-5
    k_site = np.reshape(site.arm_stiffness, (6, 6))
    np.testing.assert_allclose(centre.arm_stiffness, am.shift(k_site, offset).ravel(), rtol=0,
                               atol=1e-12 * np.abs(k_site).max())


def test_arm_site_centre_needs_a_six_hinge_chain(tmp_path):
    text = PAPER.replace('arm_site = "arm_centre"', 'arm_site = "centre"\nrigid_root = "wrist"')
    with pytest.raises(BerthError, match=r"\[geometry\] mjcf: .* has 5 hinge joints"):
        load(tmp_path, text)
