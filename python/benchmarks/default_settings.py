#!/usr/bin/env python3
"""Measures the default controller settings per built-in system (docs/benchmarks.md, "Python:
default controller settings per system"): RMPPI closed loops from random initial states of each
system's box with feedback none / iLQG / CCM (CCM where offline/metrics has the system's metric),
the settings of ccmkit.default_controller_settings(system) unless overridden.

Reports per system and feedback: the fraction of runs that converge (final state, scaled by the
box half-widths, below --tol in the max norm), the fraction of steps whose nominal state was reset
to the measured one, and the largest difference between the trajectories of two feedbacks from the
same start (0 would mean the feedback choice does not matter).

    PYTHONPATH=build/python python3 python/benchmarks/default_settings.py [--systems a,b] [--starts 4]
        [--seconds 4] [--disturbance 0.02] [--set alpha=20 --set horizon=40 ...]
"""
import argparse
import pathlib
import time

import numpy as np

import ccmkit

METRICS = pathlib.Path(__file__).resolve().parents[2] / "offline" / "metrics"


def closed_loop(system, feedback, settings, x0, steps, metric, disturbance, seed):
    """RMPPI on the system itself (RK4 at dt) with an additive disturbance per step:
    x += disturbance * half-width * sqrt(dt) * N(0, 1), the same sequence for every feedback."""
    sys_ = ccmkit.System(system)
    info = sys_.info
    half = 0.5 * (info.state_upper - info.state_lower)
    rng = np.random.default_rng(seed)
    c = ccmkit.make_controller("rmppi", "cpu", system, feedback=feedback, metric=metric if feedback == "ccm" else None,
                               settings=settings)
    x = np.array(x0, dtype=float)
    xs, resets = [x.copy()], 0
    for _ in range(steps):
        r = c.step(x)
        resets += bool(r.nominal_reset)
        x = sys_.step(x, r.u_applied, settings.dt, "rk4")
        x = x + disturbance * half * np.sqrt(settings.dt) * rng.standard_normal(info.nx)
        if not np.all(np.isfinite(x)):
            break
        xs.append(x.copy())
    return np.array(xs), resets / steps


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--systems", default=",".join(ccmkit.system_names()))
    ap.add_argument("--starts", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=4.0, help="closed-loop duration [s]")
    ap.add_argument("--start-fraction", type=float, default=0.5, help="starts uniform in this fraction of the box")
    ap.add_argument("--tol", type=float, default=0.05)
    ap.add_argument("--set", action="append", default=[], help="name=value overriding a default setting")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--disturbance", type=float, default=0.02,
                    help="additive plant disturbance, fraction of the box half-width per sqrt(s)")
    ap.add_argument("--feedbacks", default="none,ilqg,ccm")
    args = ap.parse_args()
    print(f"ccmkit {ccmkit.__version__}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    for system in args.systems.split(","):
        s = ccmkit.default_controller_settings(system)
        for kv in args.set:
            k, v = kv.split("=")
            if k == "sigma_diag":
                s.sigma = np.diag([float(a) for a in v.split(",")])
            elif isinstance(getattr(s, k), np.ndarray):
                setattr(s, k, np.array([float(a) for a in v.split(",")]))
            else:
                setattr(s, k, type(getattr(s, k))(float(v)))
        info = ccmkit.System(system).info
        half = 0.5 * (info.state_upper - info.state_lower)
        centre = 0.5 * (info.state_upper + info.state_lower)
        metric_path = METRICS / f"{system}.json"
        metric = ccmkit.load_metric(metric_path, system) if metric_path.exists() else None
        feedbacks = [f for f in args.feedbacks.split(",") if f != "ccm" or metric is not None]
        rng = np.random.default_rng(args.seed)
        args.steps = int(round(args.seconds / s.dt))
        starts = [centre + args.start_fraction * half * rng.uniform(-1, 1, info.nx) for _ in range(args.starts)]
        print(f"\n{system}: dt={s.dt} horizon={s.horizon} samples={s.samples} temperature={s.temperature} "
              f"alpha={s.alpha} sigma_diag={np.diag(s.sigma) if s.sigma.size else 'I'}")
        trajs = {}
        for fb in feedbacks:
            t0 = time.monotonic()
            conv, reset, finals = 0, [], []
            for i, x0 in enumerate(starts):
                xs, r = closed_loop(system, fb, s, x0, args.steps, metric, args.disturbance, args.seed + i)
                trajs[(fb, i)] = xs
                reset.append(r)
                final = np.max(np.abs(xs[-1] - centre) / half) if len(xs) == args.steps + 1 else np.inf
                conv += final < args.tol
                finals.append(final)
            print(f"  {fb:5s} converged {conv}/{len(starts)} (final error / half-width: max {max(finals):.3g})  "
                  f"resets {100 * np.mean(reset):5.1f} % of steps  "
                  f"({time.monotonic() - t0:.1f} s)")
        for a in range(len(feedbacks)):
            for b in range(a + 1, len(feedbacks)):
                d = max(np.max(np.abs(trajs[(feedbacks[a], i)][:min(len(trajs[(feedbacks[a], i)]), len(trajs[(feedbacks[b], i)]))]
                                      - trajs[(feedbacks[b], i)][:min(len(trajs[(feedbacks[a], i)]), len(trajs[(feedbacks[b], i)]))])
                               / half) for i in range(len(starts)))
                print(f"  max |{feedbacks[a]} - {feedbacks[b]}| / half-width: {d:.3g}")


if __name__ == "__main__":
    main()
