"""The rotation helpers: the scalar relative log map against the batched numpy ones."""

import numpy as np
import pytest

from scole_gym.physics.rotation import relative_rotvec_one, rotvec_from_dcm, rotvec_to_dcm


@pytest.mark.parametrize("scale", [0.0, 1e-9, 1e-3, 0.5, 2.5])
def test_relative_rotvec_one_matches_numpy(scale):
    rng = np.random.default_rng(3)
    for _ in range(20):
        phi = scale * rng.standard_normal(3)
        M = rotvec_to_dcm(rng.uniform(-1.0, 1.0, 3))  # a rotation well away from pi
        want = rotvec_from_dcm(rotvec_to_dcm(phi) @ M)
        got = np.array(relative_rotvec_one(phi.tolist(), M.tolist()))
        np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-14)


def test_relative_rotvec_one_inverts_rotvec_to_dcm():
    # with M = I it is the log map of exp(-skew(phi)): -phi
    phi = [0.1, -0.2, 0.05]
    np.testing.assert_allclose(relative_rotvec_one(phi, np.eye(3).tolist()), -np.array(phi), rtol=1e-12)
