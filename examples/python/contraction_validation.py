"""Contraction validation, iLQG vs CCM: track a nominal trajectory of Manchester's 3-state system from
random initial offsets with CCM feedback (certified metric) and with iLQG tracking gains, and plot
the Riemannian distance d_t = sqrt(E(x*_t, x_t)) against the bound d_0 exp(-lambda t).

    PYTHONPATH=build/python python3 examples/python/contraction_validation.py [--quick] [--out fig.png]
"""
import argparse
import pathlib

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import ccmkit  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="contraction_validation.png")
    ap.add_argument("--metric", default=str(ROOT / "offline/metrics/manchester3.json"))
    args = ap.parse_args()
    trials, T, dt = (4, 150, 0.01) if args.quick else (20, 400, 0.01)

    sys = ccmkit.System("manchester3")
    metric = ccmkit.load_metric(args.metric, system=sys)
    ccm = ccmkit.CcmFeedback(sys, metric, saturate=False)
    # Nominal: iLQG from (2, 2, 2) to the origin; its gains are the iLQG tracking feedback.
    nominal = ccmkit.ilqg_solve(sys, np.array([2.0, 2.0, 2.0]), np.zeros((T, 1)), Q=np.eye(3), R=np.eye(1),
                                dt=dt, integrator="rk4", control_limits=False)
    xs, us, K = nominal["xs"], nominal["us"], nominal["K"]

    rng = np.random.default_rng(1)
    t = dt * np.arange(T + 1)
    ratios = {"CCM": [], "iLQG": []}
    for _ in range(trials):
        x0 = xs[0] + rng.uniform(-0.5, 0.5, 3)
        for name in ratios:
            x, d = x0.copy(), []
            for k in range(T + 1):
                d.append(np.sqrt(ccm.geodesic_energy(xs[k], x)))
                if k == T:
                    break
                du = ccm.compute(x, xs[k], us[k]).k if name == "CCM" else K[k] @ (x - xs[k])
                x = sys.step(x, us[k] + du, dt, integrator="rk4")
            ratios[name].append(np.array(d) / d[0])
    bound = np.exp(-metric.contraction_rate * t)

    fig, ax = plt.subplots(figsize=(6, 4))
    for name, color in (("CCM", "tab:blue"), ("iLQG", "tab:orange")):
        for i, r in enumerate(ratios[name]):
            ax.semilogy(t, r, color=color, alpha=0.5, label=name if i == 0 else None)
    ax.semilogy(t, bound, "k--", label=r"$e^{-\lambda t}$ (certified $\lambda$ = %.2g)" % metric.contraction_rate)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$d_t / d_0$ (Riemannian)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    held = {n: float(np.mean([np.all(r <= 1.02 * bound + 1e-9) for r in v])) for n, v in ratios.items()}
    print(f"bound held on every step (2 % slack): CCM {100 * held['CCM']:.0f} %, iLQG {100 * held['iLQG']:.0f} % "
          f"of {trials} trials; figure {args.out}")
    return 0 if held["CCM"] == 1.0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
