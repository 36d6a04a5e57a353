"""Synthesis for built-in and Python-defined systems, with progress; certificates cross-checked."""
import numpy as np
import pytest

import ccmkit
from conftest import FLEX_B, FLEX_BOX, flex_f, flex_user_system, small_synthesis_settings


def test_builtin_system_synthesis_with_progress():
    s = ccmkit.default_synthesis_settings("double_integrator")
    s.contraction_rate = 0.5
    s.certify.quasi_random_points = 2000
    lines = []
    out = ccmkit.synthesize("double_integrator", s, progress=lines.append)
    assert out["result"].certified
    assert any(line.startswith("[synthesize]") for line in lines)
    m = out["metric"]
    assert m.system_name == "double_integrator" and m.contraction_rate == pytest.approx(0.5)
    assert out["file_certificate"]["passed"] and m.certificate["points_checked"] > 0


def test_python_system_metric_is_certified_by_the_compiled_model_too(flex_metric, tmp_path):
    m = flex_metric
    assert m.system_name == "flexible_link" and m.certificate["worst_margin"] >= 0
    # The same data re-checked by two independent implementations of C1: the Python-defined model
    # (dynamic evaluation) and the compiled FlexibleLink (ccm's fixed-size conditions).
    user = m.verify(system=flex_user_system(), points=3000)
    compiled = m.verify(points=3000)
    assert user["passed"] and compiled["passed"]
    assert user["worst_margin"] == pytest.approx(compiled["worst_margin"], rel=1e-9, abs=1e-12)
    assert user["worst_condition_margin"] == pytest.approx(compiled["worst_condition_margin"], rel=1e-7, abs=1e-9)
    p = tmp_path / "flex.json"
    m.save(str(p))
    assert ccmkit.load_metric(str(p), system=flex_user_system()).contraction_rate == m.contraction_rate


def test_finite_difference_jacobian_gives_the_same_certificate(flex_metric):
    fd = flex_user_system(analytic=False)
    assert not fd.analytic_jacobian
    x = np.array([0.3, -1.0, 0.2, 2.0])
    np.testing.assert_allclose(fd.A(x), flex_user_system().A(x), atol=1e-6)
    c = flex_metric.verify(system=fd, points=1000)
    assert c["passed"]


def test_infeasible_rate_is_reported_not_raised():
    s = small_synthesis_settings(lam=200.0)
    s.max_exchange_rounds = 2
    s.ipopt_max_iterations = 50
    out = ccmkit.synthesize(flex_user_system(), s)
    assert not out["result"].certified and out["result"].message
    assert out["metric"] is None


def test_user_system_errors():
    with pytest.raises(ValueError, match="B is 4 x 2, expected 4 x 1"):
        ccmkit.UserSystem("s", 4, 1, flex_f, np.zeros((4, 2)), -FLEX_BOX, FLEX_BOX)
    with pytest.raises(ValueError, match="full column rank"):
        ccmkit.UserSystem("s", 4, 1, flex_f, np.zeros((4, 1)), -FLEX_BOX, FLEX_BOX)
    with pytest.raises(TypeError, match="f must be a callable"):
        ccmkit.UserSystem("s", 4, 1, 3.0, FLEX_B, -FLEX_BOX, FLEX_BOX)
    with pytest.raises(ValueError, match=r"f\(x\) returned 3 values, expected nx = 4"):
        ccmkit.UserSystem("s", 4, 1, lambda x: np.zeros(3), FLEX_B, -FLEX_BOX, FLEX_BOX)
    with pytest.raises(ValueError, match="non-finite"):
        ccmkit.UserSystem("s", 4, 1, lambda x: np.full(4, np.nan), FLEX_B, -FLEX_BOX, FLEX_BOX)
    with pytest.raises(ValueError, match="state_lower"):
        ccmkit.UserSystem("s", 4, 1, flex_f, FLEX_B, FLEX_BOX, FLEX_BOX)

    # A Python exception inside f during synthesis arrives as that exception.
    calls = {"n": 0}

    def flaky(x):
        calls["n"] += 1
        if calls["n"] > 5:
            raise ZeroDivisionError("boom from f")
        return flex_f(x)

    sys = ccmkit.UserSystem("flaky", 4, 1, flaky, FLEX_B, -FLEX_BOX, FLEX_BOX, A=lambda x: np.eye(4))
    with pytest.raises(ZeroDivisionError, match="boom from f"):
        ccmkit.synthesize(sys, small_synthesis_settings())
    with pytest.raises(ValueError, match="metric state|metric_states"):
        s = small_synthesis_settings()
        s.metric_states = [7]  # no such state (a metric of actuated states is allowed: C2 is imposed)
        ccmkit.synthesize(flex_user_system(), s)
    with pytest.raises(TypeError):
        ccmkit.synthesize(42, small_synthesis_settings())
