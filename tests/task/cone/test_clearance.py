"""The (4.20) root, written once (robosculpt/task/cone/clearance.py): frame 6 on the clearance sphere."""

import numpy as np

from robosculpt.task import sphere_setpoint


def test_the_root_puts_frame_6_on_the_sphere_for_one_or_many_spheres():
    rng = np.random.default_rng(2022)
    n = 200
    p = rng.normal(scale=0.02, size=(n, 3))
    z = rng.normal(size=(n, 3))
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    for centre, radius in ((np.zeros(3), 0.05), (rng.normal(scale=0.005, size=(n, 3)), rng.uniform(0.03, 0.06, n))):
        q7, disc = sphere_setpoint(p, z, centre, radius)
        ok = disc >= 0
        assert ok.sum() > n // 2
        frame6 = p[ok] - q7[ok, None] * z[ok]  # frame 6 sits q7 back along the tool axis from the tip
        c = centre if centre.ndim == 1 else centre[ok]
        r = radius if np.ndim(radius) == 0 else radius[ok]
        np.testing.assert_allclose(np.linalg.norm(frame6 - c, axis=1), r, rtol=1e-12, atol=1e-15)
        # the + root: frame 6 is the farther of the two crossings along -z
        other = p[ok] - (2 * np.einsum("ij,ij->i", z[ok], p[ok] - c) - q7[ok])[:, None] * z[ok]
        np.testing.assert_allclose(np.linalg.norm(other - c, axis=1), r, rtol=1e-9)
        assert np.all(np.isneginf(q7[~ok]))
