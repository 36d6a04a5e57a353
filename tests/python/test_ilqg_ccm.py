"""iLQG solve and tracking gains; CCM feedback (capacity follows the metric)."""
import numpy as np
import pytest

import ccmkit


def test_ilqg_linear_quadratic_matches_lqr():
    # Double integrator with a quadratic cost and no limits: iLQG converges to the LQR solution
    # and its gains equal the Riccati gains computed here independently.
    s = ccmkit.System("double_integrator")
    T, dt = 40, 0.05
    x0 = np.array([1.0, -1.0, 0.0, 0.5])
    Q, R = np.eye(4), 0.1 * np.eye(2)
    out = ccmkit.ilqg_solve(s, x0, np.zeros((T, 2)), Q=Q, R=R, Qf=Q, dt=dt, control_limits=False)
    assert out["converged"] and out["xs"].shape == (T + 1, 4) and out["K"].shape == (T, 2, 4)
    assert out["cost_history"][-1] < out["cost_history"][0]
    Ad = np.eye(4) + dt * s.A(x0)
    Bd = dt * s.B(x0)
    P, K = Q.copy(), []
    for _ in range(T):
        Kt = -np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
        P = Q + Ad.T @ P @ Ad + (Bd.T @ P @ Ad).T @ Kt
        K.append(Kt)
    K = K[::-1]
    np.testing.assert_allclose(out["K"], np.array(K), rtol=1e-6, atol=1e-8)
    gains = ccmkit.tracking_gains(s, out["xs"], out["us"], Q=Q, R=R, Qf=Q, dt=dt)
    np.testing.assert_allclose(gains, np.array(K), rtol=1e-8, atol=1e-10)
    # LQR: u_t = K_t x_t along the optimal trajectory (to the solver's convergence tolerance).
    for t in range(T):
        np.testing.assert_allclose(out["us"][t], K[t] @ out["xs"][t], atol=1e-4)


def test_ilqg_errors():
    s = ccmkit.System("manchester3")
    with pytest.raises(ValueError, match="us_init has 2 columns, expected 1"):
        ccmkit.ilqg_solve(s, np.zeros(3), np.zeros((10, 2)))
    with pytest.raises(ValueError, match="dimensions, expected 2"):
        ccmkit.ilqg_solve(s, np.zeros(3), np.zeros(10))
    with pytest.raises(ValueError, match="R has smallest eigenvalue"):
        ccmkit.ilqg_solve(s, np.zeros(3), np.zeros((10, 1)), R=np.zeros((1, 1)))
    with pytest.raises(ValueError, match="x0"):
        ccmkit.ilqg_solve(s, np.array([np.nan, 0, 0]), np.zeros((10, 1)))
    with pytest.raises(ValueError, match="xs has 10 entries|xs_nom has"):
        ccmkit.tracking_gains(s, np.zeros((10, 3)), np.zeros((10, 1)))


def test_ccm_feedback_min_norm_law_properties(manchester_metric):
    fb = ccmkit.CcmFeedback("manchester3", manchester_metric)
    assert fb.capacity == min(c for c in ccmkit.ccm_capacities if c >= len(manchester_metric.exponents))
    assert fb.contraction_rate == pytest.approx(manchester_metric.contraction_rate)
    rng = np.random.default_rng(3)
    for _ in range(10):
        x, xn = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        r = fb.compute(x, xn, np.zeros(1))
        assert r.valid
        # Min-norm: k = 0 when a <= 0, else a + b^T k = 0 (the rate -2 lambda E exactly).
        if r.rate_without_feedback <= 0:
            np.testing.assert_array_equal(r.k_unsaturated, 0)
        else:
            assert r.energy_rate == pytest.approx(0, abs=1e-9 * (1 + abs(r.rate_without_feedback)))
        assert r.energy == pytest.approx(fb.geodesic_energy(xn, x), rel=1e-9)
    r0 = fb.compute(np.ones(3), np.ones(3), np.zeros(1))
    assert r0.energy == pytest.approx(0, abs=1e-14) and np.all(r0.k == 0)


def test_ccm_feedback_errors(manchester_metric):
    fb = ccmkit.CcmFeedback("manchester3", manchester_metric)
    with pytest.raises(ValueError, match="x has 2 entries, expected 3"):
        fb.compute(np.zeros(2), np.zeros(3), np.zeros(1))
    with pytest.raises(ValueError, match="not finite"):
        fb.compute(np.zeros(3), np.array([0, np.inf, 0]), np.zeros(1))
    with pytest.raises(ValueError, match="CCM law 'pid'"):
        ccmkit.CcmFeedback("manchester3", manchester_metric, law="pid")
    with pytest.raises(ValueError, match="integral law needs rho"):
        ccmkit.CcmFeedback("manchester3", manchester_metric, law="integral")
    with pytest.raises(ValueError, match="geodesic degree = 9"):
        ccmkit.CcmFeedback("manchester3", manchester_metric, geodesic_degree=9)


def test_metric_beyond_every_capacity_names_the_limit(manchester_metric):
    # 90 distinct monomials in (x1, x2, x3) (exponents <= 4), W = I: valid, but above every capacity.
    import itertools
    import json
    d = json.loads(manchester_metric.to_json())
    key = "metric"
    ex = [list(e) for e in itertools.product(range(5), repeat=3)][:90]
    d[key]["depends_on"] = [0, 1, 2]
    n = len(ex)
    assert n > max(ccmkit.ccm_capacities)
    d[key]["exponents"] = ex
    eye = np.eye(3).tolist()
    zero = np.zeros((3, 3)).tolist()
    d[key]["coefficients"] = [eye if i == 0 else zero for i in range(n)]
    with pytest.raises(ValueError, match="certificate.digest"):  # an edited file
        ccmkit.parse_metric(json.dumps(d))
    big = ccmkit.parse_metric(json.dumps(d), trust=True)
    with pytest.raises(ValueError, match=f"{n} monomials, more than the largest compiled capacity 84"):
        ccmkit.CcmFeedback("manchester3", big)
