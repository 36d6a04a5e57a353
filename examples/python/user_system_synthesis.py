"""Bring your own system: define the flexible-link robot in Python, synthesise a control contraction
metric for it, certify it densely, save it, and check the certificate against the compiled model.

    PYTHONPATH=build/python python3 examples/python/user_system_synthesis.py [--quick] [--out m.json]
"""
import argparse

import numpy as np

import ccmkit

# Single-link robot with a flexible joint: link angle/rate (x1, x2), motor angle/rate (x3, x4).
m, l, I, k, J, b, g = 1.0, 1.0, 4.0 / 3.0, 100.0, 1.0, 1.0, 9.81


def f(x):
    return np.array([x[1], m * g * l / I * np.sin(x[0]) - k / I * (x[0] - x[2]),
                     x[3], k / J * (x[0] - x[2]) - b / J * x[3]])


def A(x):  # df/dx; pass A=None to use finite differences of f instead
    return np.array([[0, 1, 0, 0],
                     [m * g * l / I * np.cos(x[0]) - k / I, 0, k / I, 0],
                     [0, 0, 0, 1],
                     [k / J, 0, -k / J, -b / J]])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="small certificate (for tests)")
    ap.add_argument("--out", default="flexible_link_metric.json")
    args = ap.parse_args()

    box = np.array([np.pi, 5.0, np.pi, 5.0])
    # The name "flexible_link" also lets the compiled model re-check the file (below).
    robot = ccmkit.UserSystem("flexible_link", nx=4, nu=1, f=f, B=np.array([[0], [0], [0], [1 / J]]),
                              state_lower=-box, state_upper=box, A=A)

    s = ccmkit.SynthesisSettings()
    s.metric_states = [0]          # W(x) may depend on unactuated states only (Killing condition)
    s.degree = 2                   # monomials 1, x1, x1^2
    s.region_lower, s.region_upper = -box, box
    s.contraction_rate = 1.0                # fixed contraction rate [1/s] (0: bisection)
    s.certify.quasi_random_points = 3000 if args.quick else 100000

    out = ccmkit.synthesize(robot, s, progress=print)
    res = out["result"]
    if not res.certified:
        raise SystemExit("not certified: " + res.message)
    metric = out["metric"]
    print(f"certified lambda = {metric.contraction_rate}, W in [{metric.w_lower}, {metric.w_upper:.1f}], "
          f"worst margin {metric.certificate['worst_margin']:.2e} on {metric.certificate['points_checked']} points")
    metric.save(args.out)

    again = ccmkit.load_metric(args.out, system="flexible_link")
    compiled = again.verify(points=s.certify.quasi_random_points)  # ccm's fixed-size C1 on the C++ model
    print(f"compiled model re-check: passed = {compiled['passed']}, worst margin {compiled['worst_margin']:.2e}")
    x, x_nom = np.array([0.3, 0, 0.3, 0]), np.zeros(4)
    g = again.geodesic(x_nom, x)
    print(f"Riemannian energy from 0 to {x}: {g['energy']:.4f} (straight line {g['straight_line_energy']:.4f})")
    return 0 if compiled["passed"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
