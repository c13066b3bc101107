"""Property tests (hypothesis) of joint_error, both formulations, against the numpy reference
(and hybrid_step finite) on generated inputs, configurations drawn at, near (1e-12 to 1 rad
away) and far from singularities."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_singular_configurations import SINGULAR

from hybridgen import HybridgenError
from hybridgen.evidence import reference as ref
from hybridgen.evidence.verify import check, norm, range_cond

RTOL = 1e-10  # double; scaled by the condition number of S J (or J) on its range, as everywhere
ARMS = ["an_hollerbach_2r", "planar_3r", "puma560", "panda"]


@st.composite
def situations(draw, singular_configurations, nq, nt):
    singular = draw(st.sampled_from(singular_configurations))
    exponent = draw(st.one_of(st.just(None), st.floats(-12, 0)))
    direction = np.array(draw(st.lists(st.floats(-1, 1), min_size=nq, max_size=nq)))
    q = np.array(singular) + (0 if exponent is None else 10.0**exponent) * direction
    rows = draw(st.lists(st.booleans(), min_size=nt, max_size=nt))
    xe = np.array(draw(st.lists(st.floats(-1, 1), min_size=nt, max_size=nt)))
    return q, np.diag(np.array(rows, dtype=float)), xe


@pytest.mark.parametrize("name", ARMS)
def test_joint_error_near_singularities(compiled, name):
    arm, lib = compiled(name)
    rcond = lib.manifest["numerics"]["rank_rtol"]

    @settings(max_examples=150, deadline=None, derandomize=True)
    @given(situations(SINGULAR[name], arm.nq, arm.nt))
    def prop(situation):
        q, S, xe = situation
        J = ref.jacobian(arm, q)
        P = np.linalg.pinv(S @ J, rcond=rcond)
        got = lib.joint_error(q, S, xe, "min_norm")
        check(
            "min_norm",
            got,
            P @ xe,
            range_cond(S @ J, rcond) * max(norm(P), 1.0) * max(norm(xe), 1e-300),
            RTOL,
        )
        try:
            original = lib.joint_error(q, S, xe, "original")
        except HybridgenError as exc:  # only a square J of lower rank may refuse
            assert exc.name == "ERR_SINGULAR" and arm.nq == arm.nt
            s = np.linalg.svd(J, compute_uv=False)
            assert s[-1] <= 1e3 * rcond * s[0]  # near the cutoff: the decision is the SVD's
            return
        Po = (
            ref.projection_map(arm, q, S, ref.ORIGINAL, rcond)
            if arm.nq != arm.nt
            else np.linalg.pinv(J, rcond) @ S
        )
        check(
            "original",
            original,
            Po @ xe,
            range_cond(J, rcond) * max(norm(Po), 1.0) * max(norm(xe), 1e-300),
            RTOL,
        )
        tau = lib.hybrid_step(
            q,
            np.zeros(arm.nq),
            lib.fk(q),
            S,
            np.zeros(arm.nt),
            np.zeros(arm.nt),
            np.full(arm.nq, 100.0),
            np.full(arm.nq, 10.0),
            np.zeros(arm.nt),
            "min_norm",
        )
        assert np.all(np.isfinite(tau))

    prop()
