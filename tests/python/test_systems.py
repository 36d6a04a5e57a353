"""Systems by name: registry, f, B, A, step, against independent truths and finite differences."""
import numpy as np
import pytest

import ccmkit
from conftest import flex_A, flex_f


def test_registry_lists_every_system_with_sizes():
    infos = ccmkit.systems()
    names = [i.name for i in infos]
    assert names == ["double_integrator", "manchester3", "pvtol", "flexible_link", "kinematic_car"]
    for i in infos:
        s = ccmkit.System(i.name)
        assert (s.nx, s.nu) == (i.nx, i.nu)
        assert i.description
        assert s.B(np.zeros(s.nx)).shape == (s.nx, s.nu)
        assert np.all(i.state_lower < i.state_upper)
    assert ccmkit.system_names() == names


@pytest.mark.parametrize("name", ["double_integrator", "manchester3", "pvtol", "flexible_link", "kinematic_car"])
def test_A_is_the_jacobian_of_f_and_B_perp_annihilates_B(name):
    s = ccmkit.System(name)
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = s.state_lower + (s.state_upper - s.state_lower) * rng.random(s.nx)
        h = 1e-6
        fd = np.column_stack([(s.f(x + h * e) - s.f(x - h * e)) / (2 * h) for e in np.eye(s.nx)])
        np.testing.assert_allclose(s.A(x), fd, atol=1e-5, rtol=1e-5)
    P = s.B_perp()
    assert P.shape == (s.nx, s.nx - s.nu)
    np.testing.assert_allclose(P.T @ s.B(np.zeros(s.nx)), 0, atol=1e-12)
    np.testing.assert_allclose(P.T @ P, np.eye(s.nx - s.nu), atol=1e-12)


def test_flexible_link_matches_an_independent_python_model():
    s = ccmkit.System("flexible_link")
    rng = np.random.default_rng(2)
    for _ in range(10):
        x = rng.uniform(-2, 2, 4)
        np.testing.assert_allclose(s.f(x), flex_f(x), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(s.A(x), flex_A(x), rtol=1e-12, atol=1e-12)


def test_step_euler_and_rk4():
    s = ccmkit.System("double_integrator")
    x, u, dt = np.array([1.0, 2.0, 0.5, -0.5]), np.array([0.3, -0.2]), 0.1
    np.testing.assert_allclose(s.step(x, u, dt), x + dt * s.dynamics(x, u))
    # Exact for a double integrator with held acceleration: RK4 integrates it exactly.
    exact = np.concatenate([x[:2] + dt * x[2:] + 0.5 * dt**2 * u, x[2:] + dt * u])
    np.testing.assert_allclose(s.step(x, u, dt, integrator="rk4"), exact, atol=1e-14)


def test_bad_arguments_raise_with_the_message():
    s = ccmkit.System("pvtol")
    with pytest.raises(ValueError, match="unknown system 'nope', expected one of: double_integrator"):
        ccmkit.System("nope")
    with pytest.raises(ValueError, match="x has 3 entries, expected 6"):
        s.f(np.zeros(3))
    with pytest.raises(ValueError, match=r"x\[1\] = nan is not finite"):
        s.A(np.array([0, np.nan, 0, 0, 0, 0.0]))
    with pytest.raises(ValueError, match="u has 1 entries, expected 2"):
        s.step(np.zeros(6), np.zeros(1), 0.1)
    with pytest.raises(ValueError, match="dt = -0.1"):
        s.step(np.zeros(6), np.zeros(2), -0.1)
    with pytest.raises(ValueError, match="integrator 'euler2'"):
        s.step(np.zeros(6), np.zeros(2), 0.1, integrator="euler2")
    with pytest.raises(TypeError):
        s.f("not an array")
    with pytest.raises(ValueError, match="x has 3 dimensions, expected a 1-D array of 6 floats"):  # a shape error
        s.f(np.zeros((2, 3, 4)))
