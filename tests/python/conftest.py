"""Shared fixtures of the ccmkit pytest suite (run by ctest as python_ccmkit, or directly with
PYTHONPATH=<build>/python python3 -m pytest tests/python)."""
import os
import pathlib

import numpy as np
import pytest

import ccmkit

SOURCE_DIR = pathlib.Path(os.environ.get("CCMKIT_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2]))
METRICS = SOURCE_DIR / "offline" / "metrics"

# Flexible-link robot (single link, flexible joint), written here independently of the C++ model.
M, L, I, SIGMA, J, DAMP, G = 1.0, 1.0, 4.0 / 3.0, 100.0, 1.0, 1.0, 9.81
FLEX_BOX = np.array([np.pi, 5.0, np.pi, 5.0])


def flex_f(x):
    return np.array([x[1], M * G * L / I * np.sin(x[0]) - SIGMA / I * (x[0] - x[2]), x[3],
                     SIGMA / J * (x[0] - x[2]) - DAMP / J * x[3]])


def flex_A(x):
    a = np.zeros((4, 4))
    a[0, 1] = 1.0
    a[1, 0] = M * G * L / I * np.cos(x[0]) - SIGMA / I
    a[1, 2] = SIGMA / I
    a[2, 3] = 1.0
    a[3, 0], a[3, 2], a[3, 3] = SIGMA / J, -SIGMA / J, -DAMP / J
    return a


FLEX_B = np.array([[0.0], [0.0], [0.0], [1.0 / J]])


def flex_user_system(name="flexible_link", analytic=True):
    return ccmkit.UserSystem(name, 4, 1, flex_f, FLEX_B, -FLEX_BOX, FLEX_BOX, A=flex_A if analytic else None)


def small_synthesis_settings(lam=1.0):
    s = ccmkit.SynthesisSettings()
    s.metric_states = [0]
    s.degree = 2
    s.region_lower = -FLEX_BOX
    s.region_upper = FLEX_BOX
    s.contraction_rate = lam
    s.certify.quasi_random_points = 3000
    s.certify.grid_budget = 200
    s.verbosity = 1
    return s


@pytest.fixture(scope="session")
def flex_metric():
    """A metric synthesised and certified for the Python-defined flexible link (about 5 s)."""
    out = ccmkit.synthesize(flex_user_system(), small_synthesis_settings(), progress=lambda line: None)
    assert out["result"].certified, out["result"].message
    return out["metric"]


@pytest.fixture(scope="session")
def manchester_metric():
    return ccmkit.load_metric(str(METRICS / "manchester3.json"))


@pytest.fixture(scope="session")
def di_metric():
    return ccmkit.load_metric(str(METRICS / "double_integrator.json"))
