"""Our IBVS on the peers' canonical scenarios: ViSP tutorial-ibvs-4pts and Corke's RVC3."""

from __future__ import annotations

import numpy as np
import pytest

from markerservo.control.ibvs_scenarios import rvc3_ibvs, visp_ibvs_4pts


def test_visp_ibvs_4pts_constant_gain_191_iterations() -> None:
    r = visp_ibvs_4pts(adaptive=False)
    print(f"ViSP tutorial-ibvs-4pts λ=0.5: ours {r.iterations}, ViSP 191")
    assert r.converged
    assert abs(r.iterations - 191) <= 1
    # the camera ends at cdMo = translation (0, 0, 0.75)
    assert np.allclose(r.final_pose[:3, 3], [0, 0, 0.75], atol=0.02)
    assert np.allclose(r.final_pose[:3, :3], np.eye(3), atol=0.03)
    # the squared error decreases monotonically under the exponential law
    assert all(b <= a for a, b in zip(r.error_history, r.error_history[1:], strict=False))


def test_visp_ibvs_4pts_adaptive_gain_at_most_91_iterations() -> None:
    r = visp_ibvs_4pts(adaptive=True)
    print(f"ViSP tutorial-ibvs-4pts adaptive(4, 0.4, 30): ours {r.iterations}, ViSP 91")
    assert r.converged
    assert r.iterations <= 91
    assert abs(r.iterations - 91) <= 1  # λ at ‖L⁺e‖∞ as vpServo does


@pytest.mark.parametrize(("depth", "reference"), [("exact", 85), (1.0, 108), (10.0, 71)])
def test_rvc3_ibvs_steps(depth: str | float, reference: int) -> None:
    r = rvc3_ibvs(depth)
    print(f"RVC3 IBVS depth={depth}: ours {r.iterations}, RVC3 {reference}")
    assert r.converged and r.final_error < 0.5
    assert r.reference_iterations == reference
    assert abs(r.iterations - reference) <= 3
