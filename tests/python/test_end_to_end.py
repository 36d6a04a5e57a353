"""End to end: the flexible-link robot defined in Python, its metric synthesised and certified, and
tracking with CCM feedback inside RMPPI, checking the Riemannian contraction bound on every step.

The bound checked at step t (nominal x*_t and control u*_t from RMPPI's report): the ancillary
closed loop, real state under u*_t + k(x_t, x*_t, u*_t), nominal under u*_t, both over one step dt,
satisfies d(x_fb, x*') <= exp(-lambda dt) d(x_t, x*_t) (1 + slack), d = sqrt(geodesic energy). The
slack 0.2 % covers the one-step Euler / zero-order-hold error (the guarantee is in continuous time);
with k = 0 the ratio exceeds it by almost ten times (checked below), so the check is discriminating.
The controllers run the compiled flexible_link model, checked equal to the Python one in test_systems.
"""
import numpy as np

import ccmkit

SLACK = 2e-3


def run(metric, feedback_on, steps=60):
    plant = ccmkit.System("flexible_link")
    st = ccmkit.ControllerSettings()
    st.dt, st.samples, st.horizon, st.candidate_samples = 0.01, 64, 20, 16
    st.sigma, st.seed = np.eye(1), 3
    st.alpha = 1e-3  # keep the nominal away from the real state (no resets), so d > 0 on most steps
    c = ccmkit.make_controller("rmppi", "cpu", plant, Q=np.diag([10, 1, 10, 1.0]), feedback="ccm", metric=metric,
                               settings=st)
    law = ccmkit.CcmFeedback(plant, metric)
    assert c.ccm_capacity == law.capacity == 4
    x = np.array([0.3, 0.0, 0.3, 0.0])
    c.set_nominal_state(np.zeros(4))
    ratios, distances = [], []
    for _ in range(steps):
        r = c.step(x)
        xn, u0 = r.x_nominal, r.u_nominal
        fb = law.compute(x, xn, u0)
        assert fb.valid and not fb.saturated and not fb.out_of_region
        k = fb.k if feedback_on else 0 * fb.k
        x_fb, xn_next = plant.step(x, u0 + k, st.dt), plant.step(xn, u0, st.dt)
        d0 = np.sqrt(law.geodesic_energy(xn, x))
        if d0 > 1e-6:
            d1 = np.sqrt(law.geodesic_energy(xn_next, x_fb))
            ratios.append(d1 / (np.exp(-metric.contraction_rate * st.dt) * d0))
            distances.append(d0)
        x = plant.step(x, r.u_applied, st.dt)
        assert np.all(np.isfinite(x)) and np.all(np.abs(r.u_applied) <= 35)
    return np.array(ratios), np.array(distances)


def test_rmppi_with_ccm_feedback_contracts_on_every_step(flex_metric):
    assert flex_metric.certificate["worst_margin"] >= 0 and flex_metric.contraction_rate == 1.0
    ratios, distances = run(flex_metric, feedback_on=True)
    assert len(ratios) >= 40  # the bound was checked on most steps (not skipped as d = 0)
    assert np.all(ratios <= 1 + SLACK), ratios.max()
    assert distances[-1] < distances[0]  # and the real state approaches RMPPI's nominal
    open_loop, _ = run(flex_metric, feedback_on=False, steps=10)
    assert open_loop.max() > 1 + 5 * SLACK  # without k the same check fails
