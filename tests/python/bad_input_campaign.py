#!/usr/bin/env python3
"""Bad-input campaign of the Python package (docs/reliability.md, "Python interface"): every case
runs in its own interpreter; the outcome is a clean exception (TypeError / ValueError /
RuntimeError / KeyboardInterrupt), a normal return, a crash (killed by a signal) or a hang (no
answer within --timeout seconds). Not part of ctest (a few minutes); run it by hand:

    PYTHONPATH=build/python python3 tests/python/bad_input_campaign.py [--jobs 2] [--timeout 30]

Prints one line per case that did not end in a documented exception or a return, then the totals.
"""
import argparse
import collections
import concurrent.futures
import os
import pathlib
import subprocess
import sys
import tempfile
import textwrap

HERE = pathlib.Path(__file__).resolve().parent
METRICS = HERE.parents[1] / "offline" / "metrics"

PRELUDE = f"""
import numpy as np, ccmkit, json
M3 = ccmkit.load_metric({str(METRICS / 'manchester3.json')!r})
S = ccmkit.System('manchester3')
FB = ccmkit.CcmFeedback('manchester3', M3)
SMALL = ccmkit.ControllerSettings(samples=8, horizon=4, candidate_samples=4)
C = ccmkit.make_controller('rmppi', 'cpu', 'manchester3', settings=SMALL)
f = lambda x: np.array([x[1], -x[0], x[3], -x[2]])
B = np.array([[0.], [0.], [0.], [1.]])
box = np.ones(4)
x3 = np.zeros(3)
"""

BAD_VALUES = {
    "None": "None", "str": "'abc'", "object": "object()", "dict": "{'a': 1}", "complex": "1 + 2j",
    "nan_vec": "np.full(3, np.nan)", "inf_vec": "np.full(3, np.inf)", "empty": "np.zeros(0)",
    "wrong_len": "np.zeros(7)", "matrix": "np.zeros((3, 3))", "huge": "np.full(3, 1e300)",
    "neg_int": "-1", "big_int": "10**30", "float": "2.5", "bool_arr": "np.ones(3, bool)",
    "obj_arr": "np.array([object()] * 3)", "str_arr": "np.array(['a', 'b', 'c'])", "list": "[1, 2]",
    "callable": "lambda x: x",
}

ENTRY_POINTS = {
    "make_controller.system": "ccmkit.make_controller('rmppi', 'cpu', system=V)",
    "make_controller.algorithm": "ccmkit.make_controller(V, 'cpu', 'manchester3', settings=SMALL)",
    "make_controller.settings": "ccmkit.make_controller('rmppi', 'cpu', 'manchester3', settings=V)",
    "make_controller.metric": "ccmkit.make_controller('rmppi', 'cpu', 'manchester3', feedback='ccm', metric=V, settings=SMALL)",
    "make_controller.Q": "ccmkit.make_controller('rmppi', 'cpu', 'manchester3', Q=V, settings=SMALL)",
    "make_controller.x_ref": "ccmkit.make_controller('rmppi', 'cpu', 'manchester3', x_ref=V, settings=SMALL)",
    "make_controller.reference": "ccmkit.make_controller('rmppi', 'cpu', 'manchester3', reference=V, settings=SMALL)",
    "ilqg_solve.system": "ccmkit.ilqg_solve(V, x3, np.zeros((5, 1)))",
    "ilqg_solve.x0": "ccmkit.ilqg_solve('manchester3', V, np.zeros((5, 1)))",
    "ilqg_solve.us_init": "ccmkit.ilqg_solve('manchester3', x3, V)",
    "ilqg_solve.Q": "ccmkit.ilqg_solve('manchester3', x3, np.zeros((5, 1)), Q=V)",
    "tracking_gains.system": "ccmkit.tracking_gains(V, np.zeros((3, 3)), np.zeros((2, 1)))",
    "tracking_gains.xs": "ccmkit.tracking_gains('manchester3', V, np.zeros((2, 1)))",
    "CcmFeedback.system": "ccmkit.CcmFeedback(V, M3)",
    "CcmFeedback.metric": "ccmkit.CcmFeedback('manchester3', V)",
    "CcmFeedback.compute": "FB.compute(V, x3, np.zeros(1))",
    "CcmFeedback.geodesic_energy": "FB.geodesic_energy(x3, V)",
    "synthesize.system": "ccmkit.synthesize(V, ccmkit.SynthesisSettings())",
    "synthesize.settings": "ccmkit.synthesize('manchester3', V)",
    "System.name": "ccmkit.System(V)",
    "System.f": "S.f(V)",
    "System.step.u": "S.step(x3, V, 0.01)",
    "System.step.dt": "S.step(x3, np.zeros(1), V)",
    "Controller.step": "C.step(V)",
    "Controller.set_nominal_state": "C.set_nominal_state(V)",
    "Controller.set_control_sequence": "C.set_control_sequence(V)",
    "Controller.set_reference": "C.set_reference(V)",
    "Metric.W": "M3.W(V)",
    "Metric.geodesic": "M3.geodesic(V, x3)",
    "Metric.verify.points": "M3.verify(points=V)",
    "Metric.verify.system": "M3.verify(system=V, points=100)",
    "Metric.save": "M3.save(V)",
    "load_metric.path": "ccmkit.load_metric(V)",
    "load_metric.system": f"ccmkit.load_metric({str(METRICS / 'manchester3.json')!r}, V)",
    "parse_metric": "ccmkit.parse_metric(V)",
    "UserSystem.f": "ccmkit.UserSystem('u', 4, 1, V, B, -box, box)",
    "UserSystem.B": "ccmkit.UserSystem('u', 4, 1, f, V, -box, box)",
    "UserSystem.state_lower": "ccmkit.UserSystem('u', 4, 1, f, B, V, box)",
    "UserSystem.nx": "ccmkit.UserSystem('u', V, 1, f, B, -box, box)",
    "ControllerSettings.threads": "s = ccmkit.ControllerSettings(); s.threads = V; ccmkit.make_controller('mppi', 'cpu', 'manchester3', settings=s).step(x3)",
    "ControllerSettings.samples": "s = ccmkit.ControllerSettings(samples=V); ccmkit.make_controller('mppi', 'cpu', 'manchester3', settings=s).step(x3)",
    "ControllerSettings.temperature": "s = ccmkit.ControllerSettings(temperature=V); ccmkit.make_controller('mppi', 'cpu', 'manchester3', settings=s).step(x3)",
    "ControllerSettings.sigma": "s = ccmkit.ControllerSettings(sigma=V); ccmkit.make_controller('mppi', 'cpu', 'manchester3', settings=s).step(x3)",
}

# Cases beyond "a bad value for one argument": the list and resource limits.
EXTRA = {
    "threads_1000_under_rlimit": """
        import resource
        vm = int([l for l in open('/proc/self/status') if l.startswith('VmSize')][0].split()[1]) * 1024
        resource.setrlimit(resource.RLIMIT_AS, (vm + 2**28, vm + 2**28))
        ccmkit.make_controller('mppi', 'cpu', 'manchester3', settings=ccmkit.ControllerSettings(threads=256)).step(x3)""",
    "threads_1000": "ccmkit.make_controller('mppi', 'cpu', 'manchester3', settings=ccmkit.ControllerSettings(threads=1000))",
    "verify_points_1e8": "M3.verify(points=10**8)",
    "verify_points_-1": "M3.verify(points=-1)",
    "edited_lambda": "j = json.loads(M3.to_json()); j['lambda'] = 50.0; ccmkit.parse_metric(json.dumps(j))",
    "edited_lambda_no_digest": "j = json.loads(M3.to_json()); j['lambda'] = 50.0; del j['certificate']['digest']; "
                               "open('/tmp/_campaign_m.json', 'w').write(json.dumps(j)); ccmkit.load_metric('/tmp/_campaign_m.json')",
    "user_system_builtin_name": "ccmkit.UserSystem('flexible_link', 4, 1, f, B, -box, box)",
    "B_callable": "ccmkit.UserSystem('u', 4, 1, f, lambda x: B, -box, box)",
    "missing_file": "ccmkit.load_metric('/nonexistent.json')",
    "step_huge_state": "C.step(np.full(3, 1e300))",
    "step_nan_state": "C.step(np.full(3, np.nan))",
}


def cases():
    out = {}
    for ep, code in ENTRY_POINTS.items():
        for vn, v in BAD_VALUES.items():
            out[f"{ep}={vn}"] = code.replace("V", v) if "V" in code else code
    # ENTRY_POINTS use V only as the placeholder; guard against accidental replacements.
    out.update({f"extra.{k}": textwrap.dedent(v) for k, v in EXTRA.items()})
    return out


# Absolute PYTHONPATH entries: the cases run in a temporary directory.
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join(os.path.abspath(p) for p in os.environ.get("PYTHONPATH", "").split(
    os.pathsep) if p))


def run_case(name, code, timeout):
    program = PRELUDE + "\ntry:\n" + textwrap.indent(code.strip(), "    ") + "\n    print('RETURNED')\n" + \
        "except (TypeError, ValueError, RuntimeError, KeyboardInterrupt) as e:\n" + \
        "    print('EXCEPTION', type(e).__name__, str(e).replace(chr(10), ' ')[:200])\n"
    try:
        r = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, timeout=timeout,
                           env=ENV, cwd=tempfile.gettempdir())  # Metric.save('abc') writes there
    except subprocess.TimeoutExpired:
        return name, "hang", ""
    if r.returncode < 0:
        return name, "crash", f"signal {-r.returncode}"
    if r.returncode != 0:
        return name, "other exception", (r.stderr.strip().splitlines() or [""])[-1]
    line = r.stdout.strip().splitlines()[-1] if r.stdout.strip() else ""
    if line.startswith("EXCEPTION"):
        return name, "exception " + line.split()[1], line
    return name, "returned", line


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=30.0)
    args = ap.parse_args()
    all_cases = cases()
    counts = collections.Counter()
    with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        for name, outcome, detail in pool.map(lambda kv: run_case(kv[0], kv[1], args.timeout), all_cases.items()):
            counts[outcome] += 1
            if outcome in ("crash", "hang", "other exception") or (name.startswith("extra.") and outcome == "returned"):
                print(f"{outcome:16s} {name}: {detail}")
    print(f"cases: {sum(counts.values())}")
    for k, v in sorted(counts.items()):
        print(f"  {k}: {v}")
    return 1 if counts["crash"] or counts["hang"] else 0


if __name__ == "__main__":
    sys.exit(main())
