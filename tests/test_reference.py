"""rmfac against an independent plain implementation of ALGORITHM.md (tests/reference.py)."""
import numpy as np
import pytest
from reference import run

import rmfac
from rmfac.kernel import SCHEMES


def _compare(sc, engine, rtol=1e-9):
    ref = run(sc.to_dict())
    res = rmfac.simulate(sc, engine=engine)
    assert res.diverged_at is None
    for k, v in ref.items():
        if k in ("chi_hat", "chi_tilde") and sc.controller.scheme != "resilient":
            continue
        got = res.arrays[k].astype(float)
        scale = max(1.0, float(np.max(np.abs(v))))
        np.testing.assert_allclose(got, v.astype(float), rtol=0, atol=rtol * scale, err_msg=k)


@pytest.mark.parametrize("name", ["leaderless", "leader-follower"])
@pytest.mark.parametrize("scheme", SCHEMES)
def test_batch_engine_matches_reference(name, scheme):
    _compare(rmfac.paper_scenario(name, scheme=scheme, steps=400), "batch")


@pytest.mark.parametrize("scheme", SCHEMES)
def test_control_engine_matches_reference(scheme):
    _compare(rmfac.paper_scenario("leader-follower", scheme=scheme, steps=120), "control")


def test_reference_options():
    """Frobenius norm, eps2 = 0, a non-identity phi0 and component-wise DoS on some agents."""
    sc = rmfac.paper_scenario("leader-follower", steps=300).replace_controller(
        matrix_norm="fro", eps2=0.0, phi0=[[-0.8, 0.1], [0.0, -1.2]], eta=0.3, mu=0.5)
    sc = sc.replace(dos=[rmfac.DosBlock([[20, 60], [100, 130]], agents=[1, 4], components=[0]),
                         rmfac.DosBlock([[50, 80]], agents="all", components=[1])])
    _compare(sc, "batch")
