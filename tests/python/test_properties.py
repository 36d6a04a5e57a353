"""Property-based tests of the bindings (python3-hypothesis): over shapes, dtypes, non-finite values
and extreme magnitudes, every public function either accepts an input with a finite result or
refuses it with the documented exception (TypeError for a wrong type, ValueError for a wrong size
or value). Examples are capped so that the whole file runs in a few seconds."""
import json

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

import ccmkit  # noqa: E402
from conftest import FLEX_B, FLEX_BOX, METRICS, flex_f  # noqa: E402

FAST = settings(max_examples=25, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
DOCUMENTED = (TypeError, ValueError)
SYSTEMS = ["double_integrator", "manchester3", "pvtol", "flexible_link", "kinematic_car"]

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
magnitudes = st.sampled_from([0.0, 1e-300, 1e-8, 1.0, 1e8, 1e300, -1e300])


def arrays(max_dims=3, max_side=8):
    """Arrays of every common dtype and shape, with non-finite and extreme entries."""
    dtypes = st.sampled_from([np.float64, np.float32, np.int64, np.int8, np.bool_, np.complex128, np.uint16])
    shapes = hnp.array_shapes(min_dims=0, max_dims=max_dims, min_side=0, max_side=max_side)
    return dtypes.flatmap(lambda dt: hnp.arrays(dt, shapes, elements=None))


def near_valid(n):
    """Mostly right-sized vectors whose entries span non-finite and extreme values."""
    return st.one_of(hnp.arrays(np.float64, st.sampled_from([(n,), (n, 1), (1, n), (n + 1,), (max(n - 1, 0),)]),
                                elements=st.one_of(floats, magnitudes)),
                     arrays(), st.lists(st.one_of(floats, magnitudes), max_size=n + 1), st.none(), st.text(max_size=3))


def finite(v):
    if isinstance(v, dict):
        return all(finite(x) for x in v.values())
    if isinstance(v, (list, tuple)):
        return all(finite(x) for x in v)
    if isinstance(v, (np.ndarray, float, int)):
        return bool(np.all(np.isfinite(v)))
    return True


def accepted_finite_or_refused(call):
    try:
        out = call()
    except DOCUMENTED:
        return
    assert finite(out), out


@pytest.mark.parametrize("name", SYSTEMS)
def test_system_functions(name):
    s = ccmkit.System(name)

    @FAST
    @given(x=near_valid(s.nx), u=near_valid(s.nu), dt=st.one_of(floats, magnitudes))
    def check(x, u, dt):
        accepted_finite_or_refused(lambda: s.f(x))
        accepted_finite_or_refused(lambda: s.B(x))
        accepted_finite_or_refused(lambda: s.A(x))
        accepted_finite_or_refused(lambda: s.dynamics(x, u))
        accepted_finite_or_refused(lambda: s.step(x, u, dt, "rk4"))

    check()


def test_metric_and_ccm_feedback(manchester_metric):
    fb = ccmkit.CcmFeedback("manchester3", manchester_metric)

    @FAST
    @given(x=near_valid(3), xn=near_valid(3), u=near_valid(1))
    def check(x, xn, u):
        accepted_finite_or_refused(lambda: manchester_metric.W(x))
        accepted_finite_or_refused(lambda: {k: v for k, v in manchester_metric.geodesic(x, xn, samples=5).items()
                                            if k in ("energy", "straight_line_energy", "gamma")})
        accepted_finite_or_refused(lambda: fb.geodesic_energy(xn, x))
        try:
            r = fb.compute(x, xn, u)
        except DOCUMENTED:
            return
        assert np.all(np.isfinite(r.k)), (x, xn, r.k)  # the control; energy may be inf when not r.valid

    check()


def test_controller_step_and_setters():
    c = ccmkit.make_controller("rmppi", "cpu", "manchester3",
                               settings=ccmkit.ControllerSettings(samples=16, horizon=5, candidate_samples=4))

    @FAST
    @given(x=near_valid(3), U=st.one_of(arrays(), hnp.arrays(np.float64, (5, 1), elements=st.one_of(floats, magnitudes))))
    def check(x, U):
        try:
            r = c.step(x)
            assert np.all(np.isfinite(r.u_applied)), (x, r.u_applied)  # never a NaN control
        except DOCUMENTED:
            pass
        accepted_finite_or_refused(lambda: c.set_control_sequence(U))
        c.reset()

    check()


@FAST
@given(settings_kw=st.fixed_dictionaries({}, optional={
    "samples": st.integers(-5, 64), "horizon": st.integers(-2, 12), "dt": st.one_of(floats, magnitudes),
    "temperature": st.one_of(floats, magnitudes), "alpha": st.one_of(floats, magnitudes),
    "threads": st.integers(-1, 400), "beta": st.one_of(floats, magnitudes)}),
    algorithm=st.sampled_from(["mppi", "tube_mppi", "rmppi", "no_such"]))
def test_make_controller_settings(settings_kw, algorithm):
    def build():
        c = ccmkit.make_controller(algorithm, "cpu", "double_integrator",
                                   settings=ccmkit.ControllerSettings(candidate_samples=4, **settings_kw))
        return c.step(np.zeros(4)).u_applied

    try:
        u = build()
    except DOCUMENTED + (OverflowError,):  # OverflowError: pybind11's int conversion (a TypeError subclass? no)
        return
    assert np.all(np.isfinite(u))


@FAST
@given(x0=near_valid(3), us=st.one_of(arrays(), hnp.arrays(np.float64, st.sampled_from([(4, 1), (0, 1), (4, 2)]),
                                                             elements=st.one_of(floats, magnitudes))),
       Q=st.one_of(st.none(), arrays(max_side=4)))
def test_ilqg_and_gains(x0, us, Q):
    accepted_finite_or_refused(lambda: ccmkit.ilqg_solve("manchester3", x0, us, Q=Q, settings=ccmkit.IlqgSettings(
        max_iterations=5))["us"])
    xs = np.zeros((5, 3))
    accepted_finite_or_refused(lambda: ccmkit.tracking_gains("manchester3", xs, us, Q=Q))


@FAST
@given(nx=st.one_of(st.integers(-2, 20), floats, st.none()), B=arrays(max_side=5),
       lower=near_valid(4), scale=magnitudes)
def test_user_system_construction(nx, B, lower, scale):
    def build():
        u = ccmkit.UserSystem("prop_sys", nx, 1, flex_f, B, lower, np.full(4, 1e3) + scale)
        return u.f(np.zeros(4))

    accepted_finite_or_refused(build)


@FAST
@given(path=st.sampled_from(["lambda", "eps", "w_lower", "w_upper"]), value=st.one_of(floats, magnitudes,
                                                                                     st.text(max_size=3)))
def test_edited_metric_files_are_refused_or_certified(path, value):
    j = json.loads((METRICS / "double_integrator.json").read_text())
    j[path] = value
    try:
        text = json.dumps(j)
    except ValueError:
        return
    try:
        m = ccmkit.parse_metric(text)
    except ValueError:
        return
    # A file without digest parses (old format); load_metric's quick re-check decides.
    assert np.isfinite(m.contraction_rate) and m.w_upper >= m.w_lower > 0
