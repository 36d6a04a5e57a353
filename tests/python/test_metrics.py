"""Metric files: load, save, verify with the dense certificate, geodesic energy and curve."""
import json

import numpy as np
import pytest

import ccmkit
from conftest import METRICS


def test_load_and_read_fields(manchester_metric):
    m = manchester_metric
    assert m.system_name == "manchester3" and (m.nx, m.nu) == (3, 1)
    assert m.contraction_rate > 0 and m.w_upper > m.w_lower > 0
    assert len(m.coefficients) == len(m.exponents)
    assert m.certificate["checker"] == "ccmkit-dense-check v1"
    x = np.array([1.0, -2.0, 0.5])
    W = m.W(x)
    # Independent evaluation of W(x) = sum_i C_i prod_a x_dep[a]^e_ia.
    ref = sum(C * np.prod([x[d] ** e for d, e in zip(m.depends_on, ex)]) for C, ex in zip(m.coefficients, m.exponents))
    np.testing.assert_allclose(W, ref)
    assert np.all(np.linalg.eigvalsh(W) >= m.w_lower * (1 - 1e-9))


def test_save_roundtrip(tmp_path, manchester_metric):
    p = tmp_path / "m.json"
    manchester_metric.save(str(p))
    again = ccmkit.load_metric(str(p), system="manchester3")
    for a, b in zip(again.coefficients, manchester_metric.coefficients):
        np.testing.assert_array_equal(a, b)
    assert json.loads(again.to_json())["system"]["name"] == "manchester3"


def test_verify_passes_for_committed_metrics_and_fails_for_a_broken_one(tmp_path, di_metric):
    c = di_metric.verify(points=2000)
    assert c["passed"] and c["worst_margin"] >= 0 and c["points_checked"] >= 2000
    # Claim a much faster rate than certified: the dense check must fail on C1.
    text = di_metric.to_json().replace(f'"lambda": {json.dumps(di_metric.contraction_rate)}', '"lambda": 50.0')
    with pytest.raises(ValueError, match="certificate.digest"):  # refused unless trusted
        ccmkit.parse_metric(text)
    broken = ccmkit.parse_metric(text, trust=True)
    assert broken.contraction_rate == 50.0
    c = broken.verify(points=2000)
    assert not c["passed"] and c["worst_condition_margin"] < 0


def test_wrong_system_for_a_metric_file():
    with pytest.raises(ValueError, match="file is for system 'manchester3', expected 'pvtol'"):
        ccmkit.load_metric(str(METRICS / "manchester3.json"), system="pvtol")
    m = ccmkit.load_metric(str(METRICS / "manchester3.json"))
    with pytest.raises(ValueError, match="expected 'double_integrator'"):
        m.verify(system="double_integrator", points=100)
    with pytest.raises(ValueError, match="expected 'double_integrator'"):
        ccmkit.CcmFeedback("double_integrator", m)


def test_load_errors(tmp_path):
    with pytest.raises(ValueError):
        ccmkit.load_metric(str(tmp_path / "missing.json"))
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "ccmkit-metric"}')
    with pytest.raises(ValueError):
        ccmkit.load_metric(str(bad))
    with pytest.raises(ValueError):
        ccmkit.parse_metric("not json")


def test_geodesic_energy_and_curve(manchester_metric, di_metric):
    # Constant metric: the geodesic is the straight line, E = dx^T M dx.
    a, b = np.zeros(4), np.array([0.5, -0.2, 0.1, 0.3])
    g = di_metric.geodesic(a, b, samples=11)
    M = np.linalg.inv(di_metric.W(a))
    assert g["energy"] == pytest.approx((b - a) @ M @ (b - a), rel=1e-10)
    assert g["gamma"].shape == (11, 4)
    np.testing.assert_allclose(g["gamma"][0], a, atol=1e-12)
    np.testing.assert_allclose(g["gamma"][-1], b, atol=1e-12)
    # Non-constant metric: energy at most the straight line's, curve from a to b.
    a3, b3 = np.zeros(3), np.array([2.0, -1.0, 1.0])
    g = manchester_metric.geodesic(a3, b3, degree=4, nodes=10)
    assert g["converged"] and g["energy"] <= g["straight_line_energy"] * (1 + 1e-12)
    np.testing.assert_allclose(g["gamma"][-1], b3, atol=1e-10)
    fb = ccmkit.CcmFeedback("manchester3", manchester_metric, geodesic_degree=4, geodesic_nodes=10)
    assert fb.geodesic_energy(a3, b3) == pytest.approx(g["energy"], rel=1e-8)
    with pytest.raises(ValueError, match="x_from has 2 entries, expected 3"):
        manchester_metric.geodesic(np.zeros(2), b3)
    with pytest.raises(ValueError, match="finite"):
        manchester_metric.geodesic(np.array([np.inf, 0, 0]), b3)
