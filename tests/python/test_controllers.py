"""The three controllers through the run-time layer (CPU), every feedback, the step report, errors."""
import numpy as np
import pytest

import ccmkit


def settings(**kw):
    s = ccmkit.ControllerSettings()
    s.samples, s.horizon, s.candidate_samples, s.dt = 64, 15, 16, 0.05
    for k, v in kw.items():
        setattr(s, k, v)
    return s


@pytest.mark.parametrize("algorithm", ["mppi", "tube_mppi", "rmppi"])
@pytest.mark.parametrize("feedback", ["none", "ilqg", "ccm"])
def test_every_combination_regulates_the_double_integrator(algorithm, feedback, di_metric):
    if algorithm == "mppi" and feedback != "none":
        with pytest.raises(ValueError, match="MPPI takes no tracking feedback"):
            ccmkit.make_controller(algorithm, "cpu", "double_integrator", feedback=feedback,
                                   metric=di_metric if feedback == "ccm" else None, settings=settings())
        return
    s = ccmkit.System("double_integrator")
    c = ccmkit.make_controller(algorithm, "cpu", s, Q=np.diag([10, 10, 1, 1]), Qf=np.eye(4), feedback=feedback,
                               metric=di_metric if feedback == "ccm" else None,
                               settings=settings(sigma=np.eye(2), horizon=20))
    assert (c.algorithm, c.feedback, c.system, c.horizon) == (algorithm, feedback, "double_integrator", 20)
    assert c.ccm_capacity == (4 if feedback == "ccm" else 0)
    x = np.array([1.0, -1.0, 0.0, 0.0])
    first = None
    for _ in range(40):
        r = c.step(x)
        first = first or r.to_dict()
        assert np.all(np.isfinite(r.u_applied)) and r.u_applied.shape == (2,)
        assert np.isfinite(r.lemma3["rhs"])
        x = s.step(x, r.u_applied, 0.05)
    assert np.linalg.norm(x[:2]) < 0.5  # from 1.41: the regulation task is done
    d = r.to_dict()
    for key in ["u_applied", "x_nominal", "u_nominal", "free_energy_real", "free_energy_nominal", "effective_samples",
                "candidate", "nominal_reset", "lemma3"]:
        assert key in d
    assert c.iteration == 40
    assert c.control_sequence.shape == (20, 2)
    # reset: the same run again (counter-based noise).
    c.reset()
    assert c.iteration == 0
    again = c.step(np.array([1.0, -1.0, 0.0, 0.0])).to_dict()
    np.testing.assert_array_equal(again["u_applied"], first["u_applied"])


def test_nominal_state_and_sequence_api():
    c = ccmkit.make_controller("rmppi", "cpu", "manchester3", settings=settings())
    c.set_nominal_state(np.array([0.1, 0.2, 0.3]))
    np.testing.assert_array_equal(c.nominal_state, [0.1, 0.2, 0.3])
    U = np.linspace(-1, 1, 15).reshape(15, 1)
    c.set_control_sequence(U)
    np.testing.assert_allclose(c.control_sequence, U)
    r = c.step(np.zeros(3))
    np.testing.assert_allclose(r.u_nominal, U[0])  # no propagation after set_nominal_state
    np.testing.assert_array_equal(r.x_nominal, [0.1, 0.2, 0.3])
    m = ccmkit.make_controller("mppi", "cpu", "manchester3", settings=settings())
    with pytest.raises(ValueError, match="MPPI has no nominal state"):
        m.set_nominal_state(np.zeros(3))
    with pytest.raises(ValueError, match="MPPI has no nominal state"):
        m.nominal_state


def test_reference_is_tracked_and_advanced():
    s = ccmkit.System("double_integrator")
    ref = np.array([[0.02 * t, 0.0, 1.0, 0.0] for t in range(200)])
    c = ccmkit.make_controller("mppi", "cpu", s, Q=np.diag([10, 10, 1, 1]), reference=ref,
                               settings=settings(dt=0.02, sigma=np.eye(2)))
    x = ref[0].copy()
    for t in range(60):
        x = s.step(x, c.step(x).u_applied, 0.02)
    assert abs(x[0] - ref[60][0]) < 0.2 and abs(x[2] - 1.0) < 0.5


def test_controller_errors(manchester_metric, di_metric):
    assert ccmkit.backend_available("cpu")
    gpu_ok, why = ccmkit.gpu_device_available()
    if not ccmkit.backend_available("gpu"):
        assert not gpu_ok and "without CUDA" in why
        with pytest.raises(ValueError, match="GPU back end not built"):
            ccmkit.make_controller("rmppi", "gpu", "manchester3")
    elif not gpu_ok:  # a CUDA build without a device (CI): a clear error at construction
        with pytest.raises(RuntimeError, match="no usable CUDA device"):
            ccmkit.make_controller("rmppi", "gpu", "manchester3")
    with pytest.raises(ValueError, match="algorithm 'ppo'"):
        ccmkit.make_controller("ppo", "cpu", "manchester3")
    with pytest.raises(ValueError, match="feedback 'lqr'"):
        ccmkit.make_controller("rmppi", "cpu", "manchester3", feedback="lqr")
    with pytest.raises(ValueError, match="needs metric"):
        ccmkit.make_controller("rmppi", "cpu", "manchester3", feedback="ccm")
    with pytest.raises(ValueError, match="expected 'manchester3'"):
        ccmkit.make_controller("rmppi", "cpu", "manchester3", feedback="ccm", metric=di_metric)
    with pytest.raises(ValueError, match="make_controller: Q is 2 x 2, expected 3 x 3"):
        ccmkit.make_controller("rmppi", "cpu", "manchester3", Q=np.eye(2))
    with pytest.raises(ValueError, match="cost: Q has smallest eigenvalue"):
        ccmkit.make_controller("rmppi", "cpu", "manchester3", Q=-np.eye(3))
    with pytest.raises(ValueError, match="rmppi settings: samples = 0"):
        ccmkit.make_controller("rmppi", "cpu", "manchester3", settings=settings(samples=0))
    with pytest.raises(ValueError, match="candidates = 4"):
        ccmkit.make_controller("rmppi", "cpu", "manchester3", settings=settings(candidates=4))
    with pytest.raises(ValueError, match="sigma"):
        ccmkit.make_controller("rmppi", "cpu", "manchester3", settings=settings(sigma=np.eye(2)))
    with pytest.raises(ValueError, match="dt = 0"):
        ccmkit.make_controller("rmppi", "cpu", "manchester3", settings=settings(dt=0.0))
    with pytest.raises(TypeError, match="system must be a built-in system name"):
        ccmkit.make_controller("rmppi", "cpu", 3.5)
    c = ccmkit.make_controller("tube_mppi", "cpu", "manchester3", feedback="ccm", metric=manchester_metric,
                               settings=settings())
    with pytest.raises(ValueError, match="x has 4 entries, expected 3"):
        c.step(np.zeros(4))
    with pytest.raises(ValueError, match="not finite"):
        c.step(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="set_control_sequence: U is 3 x 1, expected 15 x 1"):
        c.set_control_sequence(np.zeros((3, 1)))
    with pytest.raises(ValueError, match="reference has 2 columns"):
        c.set_reference(np.zeros((5, 2)))
    assert np.all(np.isfinite(c.step(np.zeros(3)).u_applied))  # still usable after the errors


def _default_closed_loop(system, feedback, x0, seconds, disturbance_seed=None):
    """RMPPI with the system's default settings on the system itself (RK4 at dt), Q = I, x_ref = 0."""
    plant = ccmkit.System(system)
    s = ccmkit.default_controller_settings(system)
    c = ccmkit.make_controller("rmppi", "cpu", system, feedback=feedback)
    half = 0.5 * (plant.info.state_upper - plant.info.state_lower)
    rng = np.random.default_rng(disturbance_seed) if disturbance_seed is not None else None
    x = np.array(x0, dtype=float)
    xs = [x]
    for _ in range(int(round(seconds / s.dt))):
        x = plant.step(x, c.step(x).u_applied, s.dt, "rk4")
        if rng is not None:  # the same disturbance sequence for every feedback
            x = x + 0.02 * half * np.sqrt(s.dt) * rng.standard_normal(x.size)
        xs.append(x)
    return np.array(xs)


def test_default_settings_regulate_manchester3_from_the_box_and_the_feedback_matters():
    # docs/benchmarks.md, "Python: default controller settings per system" (the full measurement:
    # python/benchmarks/default_settings.py). Starts drawn from the whole box; converged = every
    # state within 5 % of its half-width after 6 s.
    info = ccmkit.System("manchester3").info
    half = 0.5 * (info.state_upper - info.state_lower)
    rng = np.random.default_rng(3)
    for x0 in [rng.uniform(info.state_lower, info.state_upper) for _ in range(2)]:
        for fb in ("none", "ilqg"):
            xs = _default_closed_loop("manchester3", fb, x0, 6.0)
            assert np.max(np.abs(xs[-1]) / half) < 0.05, (x0, fb, xs[-1])
    # With a plant disturbance the tracking feedback acts, so the trajectories differ.
    a = _default_closed_loop("manchester3", "none", [4.0, -3.0, 2.0], 2.0, disturbance_seed=1)
    b = _default_closed_loop("manchester3", "ilqg", [4.0, -3.0, 2.0], 2.0, disturbance_seed=1)
    assert np.max(np.abs(a - b) / half) > 1e-3


def test_pvtol_default_plan_starts_at_hover_and_reset_restores_it():
    s = ccmkit.default_controller_settings("pvtol")
    c = ccmkit.make_controller("rmppi", "cpu", "pvtol")
    hover = np.tile(s.shift_fill, (s.horizon, 1))
    assert np.allclose(c.control_sequence, hover)
    c.step(np.zeros(6))
    assert not np.allclose(c.control_sequence, hover)
    c.reset()
    assert np.allclose(c.control_sequence, hover)
    # A zero fill (every other system) leaves the initial plan at zero (clamped to the box).
    assert np.allclose(ccmkit.make_controller("mppi", "cpu", "manchester3").control_sequence, 0.0)


def test_step_report_fields_are_declared_once_and_carry_the_likelihood_ratio_gap():
    # runtime/report_fields.hpp drives the C++ report, the properties and to_dict(): they agree.
    c = ccmkit.make_controller("rmppi", "cpu", "manchester3", feedback="ilqg")
    r = c.step(np.zeros(3))
    d = r.to_dict()
    for name in ("free_energy_real", "candidate", "contraction_estimate", "step_distance", "tracking_distance",
                 "likelihood_ratio_gap"):
        assert d[name] == getattr(r, name)
    assert set(d["lemma3"]) == set(r.lemma3) and "likelihood_ratio_gap" in d["lemma3"]
    # G_LR (docs/lemma3.md, Step 4): zero without feedback in the rollouts, non-zero with iLQG gains
    # once the real state is away from the nominal one.
    x = np.zeros(3)
    for _ in range(5):
        r = c.step(x)
        x = x + np.array([0.5, -0.3, 0.2])
    assert np.isfinite(r.likelihood_ratio_gap) and r.likelihood_ratio_gap != 0.0
    n = ccmkit.make_controller("rmppi", "cpu", "manchester3", feedback="none")
    for _ in range(3):
        assert n.step(np.array([1.0, 0.5, -0.5])).likelihood_ratio_gap == 0.0
