"""TRIAD and TRIAID on synthetic, noise-free vectors: the known rotation and the known
increment come back, with the covariances of eqs. 14 and 15."""

import numpy as np
import pytest

import triaid

G = 9.81
DIP = np.radians(64.0)  # Berlin's inclination
FIELD_NAV = 49.0 * np.array([0.0, np.cos(DIP), -np.sin(DIP)])  # µT, ENU, magnetic north = +y
UP_NAV = np.array([0.0, 0.0, G])

# Noise-free inputs: every result is a few dozen floating-point operations away from the
# exact value, each off by at most 1.1e-16 relative, and TRIAD's conditioning is
# 1 / sin(angle between the vectors) = 1 / sin(154 deg) ~ 2.3 here. The errors are therefore
# of order 1e-14 rad at most; 1e-12 leaves a factor 100 for the log map and normalisations.
TOL_RAD = 1e-12


def quat_mul(p, q):
    w1, x1, y1, z1 = np.moveaxis(p, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def quat_exp(v):
    v = np.asarray(v, float)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    axis = np.divide(v, angle, out=np.zeros_like(v), where=angle > 0)
    return np.concatenate([np.cos(angle / 2), np.sin(angle / 2) * axis], axis=-1)


def rotation_matrix(q):
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def body_vectors(q):
    """Accelerometer and magnetometer seen in the body frame of nav_from_body q."""
    r = rotation_matrix(q)  # nav_from_body
    return r.swapaxes(-1, -2) @ UP_NAV, r.swapaxes(-1, -2) @ FIELD_NAV


def angle_between(p, q):
    """Rotation angle of p^-1 q, rad (sign of the quaternions ignored), by atan2 of the
    vector and scalar parts (an arccos of the dot product would lose half the digits)."""
    e = quat_mul(p * np.array([1, -1, -1, -1]), q)
    return 2 * np.arctan2(np.linalg.norm(e[..., 1:], axis=-1), np.abs(e[..., 0]))


def random_quats(n, seed):
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


@pytest.mark.parametrize("anchor", ["accelerometer", "magnetometer"])
def test_triad_recovers_a_known_rotation(anchor):
    q = random_quats(200, seed=1)
    acc, mag = body_vectors(q)
    est, cov = triaid.triad(acc, mag, anchor=anchor, inclination=DIP)
    assert est.shape == (200, 4) and cov.shape == (200, 3, 3)
    # Hamilton w, x, y, z, nav_from_body: the same rotation.
    assert np.max(angle_between(est, q)) < TOL_RAD
    # With the dip taken from the first row (the default) or given as the field vector, the
    # same rotation again.
    for kwargs in ({}, {"field": FIELD_NAV}):
        est2, _ = triaid.triad(acc, mag, anchor=anchor, **kwargs)
        assert np.max(angle_between(est2, q)) < TOL_RAD


@pytest.mark.parametrize("anchor", ["accelerometer", "magnetometer"])
def test_triad_covariance_is_eq_15(anchor):
    q = random_quats(50, seed=2)
    acc, mag = body_vectors(q)
    noise = dict(
        accel_noise_std=0.05, accel_quantisation=0.02, mag_noise_std=0.3, mag_quantisation=0
    )
    _, cov = triaid.triad(acc, mag, anchor=anchor, **noise)
    # Angular std per perpendicular axis: sqrt(std² + step²/12) / |v|.
    sa = np.sqrt(0.05**2 + 0.02**2 / 12) / G
    sm = 0.3 / np.linalg.norm(FIELD_NAV)
    a = acc / np.linalg.norm(acc, axis=1, keepdims=True)
    m = mag / np.linalg.norm(mag, axis=1, keepdims=True)
    w1, w2, s1, s2 = (a, m, sa, sm) if anchor == "accelerometer" else (m, a, sm, sa)
    cross2 = np.sum(np.cross(w1, w2) ** 2, axis=1)[:, None, None]
    dot = np.sum(w1 * w2, axis=1)[:, None, None]
    outer = lambda u, v: u[:, :, None] * v[:, None, :]  # noqa: E731
    want = s1**2 * np.eye(3) + (
        s1**2 * dot * (outer(w1, w2) + outer(w2, w1)) + (s2**2 - s1**2) * outer(w1, w1)
    ) / cross2
    # The same formula evaluated in another order: relative rounding differences only.
    np.testing.assert_allclose(cov, want, rtol=1e-10, atol=1e-12 * s1**2)


def test_triad_rows_without_a_magnetometer_value_are_nan():
    q = random_quats(5, seed=3)
    acc, mag = body_vectors(q)
    mag[2] = np.nan
    est, cov = triaid.triad(acc, mag, inclination=DIP)
    assert np.isnan(est[2]).all() and np.isnan(cov[2]).all()
    assert np.isfinite(np.delete(est, 2, axis=0)).all()


def constant_rate(n, dt, omega, seed=4):
    t = np.arange(n) * dt
    q0 = random_quats(1, seed)[0]
    # Body-frame increments: q_k = q0 Exp(omega t_k).
    q = quat_mul(np.broadcast_to(q0, (n, 4)), quat_exp(np.outer(t, omega)))
    acc, mag = body_vectors(q)
    return t, acc, mag, q


def test_triaid_increments_of_a_constant_rate_are_the_true_increment():
    omega = np.array([0.4, -0.25, 0.9])  # rad/s, body frame
    dt = 0.01
    t, acc, mag, _ = constant_rate(300, dt, omega)
    inc = triaid.triaid_increments(t, acc, mag)
    assert len(inc["t"]) == 299
    np.testing.assert_array_equal(inc["index"], np.arange(1, 300))
    np.testing.assert_array_equal(inc["start_index"], np.arange(299))
    np.testing.assert_allclose(inc["dt"], np.diff(t), rtol=0, atol=1e-15)
    assert np.max(np.abs(inc["dtheta"] - omega * dt)) < TOL_RAD
    # Rows of NaN (not fresh) are spanned: every third row missing, the increments span the
    # gap and equal omega times their span.
    mag[1::3] = np.nan
    inc = triaid.triaid_increments(t, acc, mag)
    span = inc["dt"][:, None]
    assert set(np.round(inc["dt"] / dt).astype(int)) == {1, 2}
    np.testing.assert_array_equal(inc["index"] - inc["start_index"], np.round(inc["dt"] / dt))
    assert np.max(np.abs(inc["dtheta"] - omega * span)) < TOL_RAD
    # The paper's small-angle extraction is only first-order right: off by far more.
    paper = triaid.triaid_increments(t, acc, mag, extraction="paper-small-angle")
    assert np.max(np.abs(paper["dtheta"] - omega * span)) > 1e3 * TOL_RAD


def test_triaid_covariances_are_eq_14_and_the_shared_frame():
    omega = np.array([1.5, 0.3, -0.7])
    t, acc, mag, q = constant_rate(40, 0.02, omega, seed=5)
    inc = triaid.triaid_increments(t, acc, mag)
    _, p = triaid.triad(acc, mag)  # same default noise models
    r = rotation_matrix(q)
    # dA_n = body_n_from_body_{n-1} = R_nᵀ R_{n-1}.
    da = r[1:].swapaxes(-1, -2) @ r[:-1]
    want = p[1:] + da @ p[:-1] @ da.swapaxes(-1, -2)
    scale = np.max(np.abs(want))
    np.testing.assert_allclose(inc["covariance"], want, rtol=1e-9, atol=1e-12 * scale)
    # Consecutive increments share a frame: Cov(eps_{n-1}, eps_n) = -P_{n-1} dA_nᵀ.
    cross = -(p[:-1] @ da.swapaxes(-1, -2))
    assert np.isnan(inc["cross_covariance"][0]).all()
    np.testing.assert_allclose(
        inc["cross_covariance"][1:], cross[1:], rtol=1e-9, atol=1e-12 * scale
    )


def test_degenerate_rows_raise_or_are_skipped():
    omega = np.array([0.0, 0.0, 0.5])
    t, acc, mag, _ = constant_rate(10, 0.01, omega, seed=6)
    mag[4] = acc[4] * 3.0 + 1e-3  # parallel to the accelerometer
    with pytest.raises(ValueError, match=r"acc/mag\[4\]: accelerometer and magnetometer at t = 0.04 s"):
        triaid.triaid_increments(t, acc, mag)
    with pytest.raises(ValueError, match=r"acc/mag\[4\]: accelerometer and magnetometer are"):
        triaid.triad(acc, mag)
    est, _ = triaid.triad(acc, mag, degenerate="skip")
    assert np.isnan(est[4]).all() and np.isfinite(est[5]).all()
    inc = triaid.triaid_increments(t, acc, mag, degenerate="skip")
    assert 4 not in inc["index"] and 4 not in inc["start_index"]
    assert np.allclose(inc["dtheta"], omega * inc["dt"][:, None], atol=TOL_RAD, rtol=0)


def test_measurement_options_are_checked():
    t, acc, mag, _ = constant_rate(5, 0.01, np.zeros(3))
    for kwargs, pattern in [
        ({"anchor": "gyro"}, "anchor"),
        ({"min_angle": 2.0}, "min_angle"),
        ({"mag_noise_std": -1.0}, "mag_noise"),
        ({"degenerate": "ignore"}, "degenerate"),
    ]:
        with pytest.raises(ValueError, match=pattern):
            triaid.triad(acc, mag, **kwargs)
    with pytest.raises(ValueError, match="extraction"):
        triaid.triaid_increments(t, acc, mag, extraction="euler")
    with pytest.raises(ValueError, match=r"time jumped by 0.04 s at t = 0.04 s"):
        triaid.triaid_increments(t, acc, np.where(np.arange(5)[:, None] % 4 == 0, mag, np.nan), max_dt=0.03)
    with pytest.raises(ValueError, match=r"t\[3\]: time did not increase"):
        triaid.triaid_increments(np.array([0, 1, 2, 2, 3.0]), acc, mag)
