"""No crash, no hang, no silent misuse: None and wrong types, thread limits under a memory limit,
interruption with SIGINT, metric-file digests and fingerprints (issue 34)."""
import json
import os
import pathlib
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import ccmkit
from conftest import FLEX_B, FLEX_BOX, METRICS, flex_f

BUILD_PYTHONPATH = os.environ.get("PYTHONPATH", "")


def run_python(code, timeout=60):
    """Runs code in a fresh interpreter (a crash or hang there cannot take the test run with it)."""
    env = dict(os.environ, PYTHONPATH=BUILD_PYTHONPATH + os.pathsep + str(pathlib.Path(__file__).parent))
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=timeout, env=env)


# ---- None and wrong types: TypeError naming the argument ---------------------------------------

def _entry_points(metric):
    s = ccmkit.System("manchester3")
    c = ccmkit.make_controller("rmppi", "cpu", "manchester3", settings=ccmkit.ControllerSettings(samples=8, horizon=4,
                                                                                               candidate_samples=4))
    fb = ccmkit.CcmFeedback("manchester3", metric)
    x = np.zeros(3)
    return [
        ("make_controller", "system", lambda v: ccmkit.make_controller("rmppi", "cpu", system=v)),
        ("make_controller", "algorithm", lambda v: ccmkit.make_controller(v, "cpu", "manchester3")),
        ("make_controller", "settings", lambda v: ccmkit.make_controller("rmppi", "cpu", "manchester3", settings=v)),
        ("make_controller", "metric", lambda v: ccmkit.make_controller("rmppi", "cpu", "manchester3", feedback="ccm",
                                                                       metric=v)),
        ("make_controller", "Q", lambda v: ccmkit.make_controller("rmppi", "cpu", "manchester3", Q=v)),
        ("ilqg_solve", "system", lambda v: ccmkit.ilqg_solve(v, x, np.zeros((5, 1)))),
        ("ilqg_solve", "x0", lambda v: ccmkit.ilqg_solve("manchester3", v, np.zeros((5, 1)))),
        ("ilqg_solve", "us_init", lambda v: ccmkit.ilqg_solve("manchester3", x, v)),
        ("tracking_gains", "system", lambda v: ccmkit.tracking_gains(v, np.zeros((3, 3)), np.zeros((2, 1)))),
        ("tracking_gains", "xs", lambda v: ccmkit.tracking_gains("manchester3", v, np.zeros((2, 1)))),
        ("CcmFeedback", "system", lambda v: ccmkit.CcmFeedback(v, metric)),
        ("CcmFeedback", "metric", lambda v: ccmkit.CcmFeedback("manchester3", v)),
        ("CcmFeedback.compute", "x", lambda v: fb.compute(v, x, np.zeros(1))),
        ("CcmFeedback.compute", "u_nom", lambda v: fb.compute(x, x, v)),
        ("synthesize", "system", lambda v: ccmkit.synthesize(v, ccmkit.SynthesisSettings())),
        ("synthesize", "settings", lambda v: ccmkit.synthesize("manchester3", v)),
        ("System.f", "x", lambda v: s.f(v)),
        ("System.step", "u", lambda v: s.step(x, v, 0.01)),
        ("Controller.step", "x", lambda v: c.step(v)),
        ("Controller.set_nominal_state", "x", lambda v: c.set_nominal_state(v)),
        ("Metric.W", "x", lambda v: metric.W(v)),
        ("Metric.geodesic", "x_from", lambda v: metric.geodesic(v, x)),
        ("Metric.verify", "points", lambda v: metric.verify(points=v)),
        ("load_metric", "path", lambda v: ccmkit.load_metric(v)),
        ("UserSystem", "f", lambda v: ccmkit.UserSystem("u", 4, 1, v, FLEX_B, -FLEX_BOX, FLEX_BOX)),
        ("UserSystem", "B", lambda v: ccmkit.UserSystem("u", 4, 1, flex_f, v, -FLEX_BOX, FLEX_BOX)),
        ("UserSystem", "state_lower", lambda v: ccmkit.UserSystem("u", 4, 1, flex_f, FLEX_B, v, FLEX_BOX)),
    ]


@pytest.mark.parametrize("bad", [None, "text", object(), {"a": 1}, 1 + 2j])
def test_none_and_wrong_types_raise_type_error_naming_the_argument(bad, manchester_metric):
    none_ok = {"settings", "metric", "Q"}  # None means: the defaults / not given
    for where, arg, call in _entry_points(manchester_metric):
        if bad is None and arg in none_ok:
            continue
        if isinstance(bad, str) and arg in ("system", "metric", "path", "algorithm"):
            continue  # strings are valid there (a name or a path)
        with pytest.raises(TypeError) as e:
            call(bad)
        assert arg in str(e.value), (where, arg, str(e.value))


def test_metric_given_as_a_path_is_loaded_and_checked():
    c = ccmkit.make_controller("rmppi", "cpu", "manchester3", feedback="ccm", metric=str(METRICS / "manchester3.json"),
                               settings=ccmkit.ControllerSettings(samples=8, horizon=4, candidate_samples=4))
    assert c.feedback == "ccm"
    fb = ccmkit.CcmFeedback("manchester3", METRICS / "manchester3.json")  # os.PathLike
    assert fb.capacity > 0
    with pytest.raises(ValueError, match="expected 'pvtol'"):
        ccmkit.CcmFeedback("pvtol", str(METRICS / "manchester3.json"))


def test_user_system_is_refused_where_only_built_in_systems_work():
    u = ccmkit.UserSystem("my_link", 4, 1, flex_f, FLEX_B, -FLEX_BOX, FLEX_BOX)
    with pytest.raises(TypeError, match="UserSystem.*synthesize, load_metric and Metric.verify only"):
        ccmkit.make_controller("rmppi", "cpu", u)


def test_a_callable_input_matrix_is_refused_with_an_explanation():
    with pytest.raises(TypeError, match="state-dependent input matrix B\\(x\\) is not supported"):
        ccmkit.UserSystem("u", 4, 1, flex_f, lambda x: FLEX_B, -FLEX_BOX, FLEX_BOX)


def test_messages_print_numbers_short():
    with pytest.raises(ValueError) as e:
        ccmkit.UserSystem("u", 4, 1, flex_f, FLEX_B, np.full(4, 1e300), np.full(4, 1e300))
    assert len(str(e.value)) < 200 and "1e+300" in str(e.value)


def test_extreme_states_give_finite_results_or_errors_with_short_numbers():
    huge = np.full(3, 1e300)
    for call in (lambda: ccmkit.System("manchester3").f(huge), lambda: ccmkit.System("manchester3").step(
            huge, np.zeros(1), 0.01), lambda: ccmkit.load_metric(METRICS / "manchester3.json").W(huge),
                 lambda: ccmkit.load_metric(METRICS / "manchester3.json").geodesic(huge, np.zeros(3))):
        with pytest.raises(ValueError, match="not finite"):
            call()
    c = ccmkit.make_controller("rmppi", "cpu", "manchester3",
                               settings=ccmkit.ControllerSettings(samples=8, horizon=4, candidate_samples=4))
    with pytest.raises(RuntimeError) as e:
        c.step(huge)
    assert "1e+300" in str(e.value) and not re.search(r"\d{20}", str(e.value))


def test_geodesic_names_the_python_arguments_and_the_supported_dimensions(manchester_metric):
    with pytest.raises(ValueError, match="x_to has 2 entries, expected 3"):
        manchester_metric.geodesic(np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match=r"x_from\[0\] = nan is not finite"):
        manchester_metric.geodesic(np.array([np.nan, 0, 0]), np.zeros(3))
    assert ccmkit.geodesic_state_dimensions == [2, 3, 4, 6]


@pytest.mark.parametrize("points", [-1, 1.5, 10**12, 10**8])
def test_verify_refuses_bad_point_counts(points, di_metric):
    with pytest.raises(ValueError, match="points"):
        di_metric.verify(points=points)
    with pytest.raises(ValueError, match="threads"):
        di_metric.verify(points=10, threads=1000)


# ---- threads ----------------------------------------------------------------------------------

def test_thread_count_has_an_upper_bound():
    assert ccmkit.max_threads == 256
    with pytest.raises(ValueError, match="threads = 1000, expected 1..256"):
        ccmkit.make_controller("mppi", "cpu", "manchester3", settings=ccmkit.ControllerSettings(threads=1000))


def test_many_threads_under_a_memory_limit_fail_cleanly():
    # Address space: what the interpreter uses now plus 256 MiB. Each thread reserves its stack
    # (8 MiB by default), so 256 threads cannot start; the pool must stop the ones it started and
    # raise, not hang or abort.
    r = run_python("""
        import resource, ccmkit, numpy as np
        vm = int([l for l in open('/proc/self/status') if l.startswith('VmSize')][0].split()[1]) * 1024
        limit = vm + 256 * 2**20
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
        try:
            c = ccmkit.make_controller('mppi', 'cpu', 'manchester3',
                                       settings=ccmkit.ControllerSettings(threads=256, samples=64, horizon=5))
            c.step(np.zeros(3))
            print('STARTED')
        except RuntimeError as e:
            print('REFUSED', e)
        # The process is still usable: a small controller works.
        c = ccmkit.make_controller('mppi', 'cpu', 'manchester3', settings=ccmkit.ControllerSettings(threads=2))
        c.step(np.zeros(3))
        print('OK')
    """, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "REFUSED ThreadPool: could not start 256 threads" in r.stdout, r.stdout
    assert r.stdout.strip().endswith("OK")


# ---- interruption -----------------------------------------------------------------------------

INTERRUPT = """
    import os, signal, threading, time, ccmkit, numpy as np
    from conftest import METRICS
    sent = []
    def interrupt():
        sent.append(time.monotonic())
        os.kill(os.getpid(), signal.SIGINT)
    {setup}
    threading.Timer(0.5, interrupt).start()
    try:
        {call}
        print('FINISHED')
    except KeyboardInterrupt:
        print('INTERRUPTED', time.monotonic() - sent[0])
"""


@pytest.mark.parametrize("setup,call", [
    # 5 to 20 s each without interruption on an idle machine (about 300 MB of points or noise)
    ("m = ccmkit.load_metric(str(METRICS / 'pvtol.json'))", "m.verify(points=3_000_000, threads=2)"),
    ("c = ccmkit.make_controller('rmppi', 'cpu', 'pvtol', settings=ccmkit.ControllerSettings(samples=20000, "
     "horizon=1000, threads=2))", "c.step(np.zeros(6))"),
    ("c = ccmkit.make_controller('mppi', 'cpu', 'manchester3', settings=ccmkit.ControllerSettings(samples=10000, "
     "horizon=4000))", "c.step(np.zeros(3))"),
], ids=["verify", "rmppi_step_2_threads", "mppi_step_1_thread"])
def test_sigint_interrupts_a_long_call(setup, call):
    r = run_python(INTERRUPT.format(setup=setup, call=call), timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("INTERRUPTED"), r.stdout + r.stderr
    # From the signal to KeyboardInterrupt: the library polls every few milliseconds (2 s of slack
    # for a loaded CI machine).
    assert float(r.stdout.split()[1]) < 2.0


@pytest.mark.parametrize("system,solver,latency", [
    ("flex_user_system()", "sdp", 2.0),
    # PVTOL at degree 4 with Ipopt: the first NLP solve alone takes about a minute; Ipopt's
    # per-iteration callback polls the hook (offline/src/ccm_nlp.cpp), so the latency is one
    # iteration. (SDPA polls only between its solves: see docs/reliability.md.)
    ("'pvtol'", "ipopt", 3.0),
], ids=["user_system", "pvtol_ipopt"])
def test_sigint_interrupts_a_synthesis(system, solver, latency):
    # A UserSystem: the signal is raised inside its Python f (milliseconds).
    r = run_python(INTERRUPT.format(setup=f"from conftest import flex_user_system, small_synthesis_settings\n"
                                          f"    system = {system}\n"
                                          f"    s = small_synthesis_settings() if not isinstance(system, str) else "
                                          f"ccmkit.default_synthesis_settings(system)\n"
                                          f"    s.solver = '{solver}'\n"
                                          # the SDP back end solves the small problem in well under the
                                          # 0.5 s before the signal: a long dense check keeps it busy
                                          f"    s.certify.quasi_random_points = 2_000_000",
                                    call="ccmkit.synthesize(system, s)"), timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("INTERRUPTED"), r.stdout + r.stderr
    assert float(r.stdout.split()[1]) < latency


def test_the_process_is_usable_after_an_interrupt():
    # The controllers' strong guarantee (docs/reliability.md, section 2): an interrupted step leaves
    # the controller as it was, and it steps on normally.
    r = run_python("""
        import os, signal, threading, numpy as np, ccmkit
        c = ccmkit.make_controller('mppi', 'cpu', 'manchester3',
                                   settings=ccmkit.ControllerSettings(samples=10000, horizon=4000))
        before = (c.iteration, c.control_sequence.copy())
        threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
        try:
            c.step(np.zeros(3))
        except KeyboardInterrupt:
            print('INTERRUPTED')
        assert c.iteration == before[0] and np.array_equal(c.control_sequence, before[1])
        r = ccmkit.make_controller('mppi', 'cpu', 'manchester3').step(np.zeros(3))
        assert np.all(np.isfinite(r.u_applied))
        print('USABLE')
    """, timeout=120)
    assert r.stdout.split() == ["INTERRUPTED", "USABLE"], r.stdout + r.stderr


# ---- metric files: digest and fingerprint -----------------------------------------------------

def _edited(metric, key, value):
    j = json.loads(metric.to_json())
    j[key] = value
    return json.dumps(j)


def test_written_files_carry_a_digest_and_a_fingerprint(tmp_path, manchester_metric):
    p = tmp_path / "m.json"
    manchester_metric.save(p)
    j = json.loads(p.read_text())
    assert j["certificate"]["digest"].startswith("fnv1a64:")
    assert len(j["system"]["fingerprint"]["points"]) == 4
    again = ccmkit.load_metric(p, "manchester3")
    assert again.has_fingerprint and again.certificate["digest"] == j["certificate"]["digest"]


def test_an_edited_claim_is_refused_unless_trusted(tmp_path, manchester_metric):
    text = _edited(manchester_metric, "lambda", 50.0)
    with pytest.raises(ValueError, match="certificate.digest.*edited after certification"):
        ccmkit.parse_metric(text)
    p = tmp_path / "edited.json"
    p.write_text(text)
    with pytest.raises(ValueError, match="digest"):
        ccmkit.load_metric(p)
    assert ccmkit.load_metric(p, trust=True).contraction_rate == 50.0


def test_an_edited_file_without_digest_fails_the_quick_recheck(tmp_path, manchester_metric):
    j = json.loads(_edited(manchester_metric, "lambda", 50.0))
    del j["certificate"]["digest"]
    p = tmp_path / "old_format_edited.json"
    p.write_text(json.dumps(j))
    with pytest.raises(ValueError, match="certificate of .* does not hold"):
        ccmkit.load_metric(p)
    # The committed file (no digest either) passes the same re-check.
    assert ccmkit.load_metric(METRICS / "manchester3.json").contraction_rate > 0


def test_a_metric_for_other_dynamics_under_a_built_in_name_is_refused(manchester_metric):
    j = json.loads(manchester_metric.to_json())
    j["system"]["fingerprint"]["f"][0][0] += 1.0
    del j["certificate"]["digest"]
    with pytest.raises(ValueError, match="system.fingerprint.f: .* the metric is for other dynamics"):
        ccmkit.parse_metric(json.dumps(j))


def test_a_user_system_named_like_a_built_in_one_needs_its_dynamics():
    # The conftest model is the built-in flexible link, written independently: accepted.
    from conftest import flex_user_system
    assert flex_user_system().name == "flexible_link"
    with pytest.raises(ValueError, match="the name 'flexible_link' is a built-in system's, but its f differs"):
        ccmkit.UserSystem("flexible_link", 4, 1, lambda x: flex_f(x) * 2, FLEX_B, -FLEX_BOX, FLEX_BOX)
    with pytest.raises(ValueError, match="is a built-in system's, which has nx = 3"):
        ccmkit.UserSystem("manchester3", 4, 1, flex_f, FLEX_B, -FLEX_BOX, FLEX_BOX)


def test_user_system_metric_fingerprint_is_checked_on_load(tmp_path, flex_metric):
    p = tmp_path / "flex.json"
    flex_metric.save(p)
    other = ccmkit.UserSystem("my_link", 4, 1, flex_f, FLEX_B, -FLEX_BOX, FLEX_BOX)
    j = json.loads(p.read_text())
    j["system"]["name"] = "my_link"
    j["system"]["fingerprint"]["f"][1][1] *= -1
    del j["certificate"]["digest"]
    p.write_text(json.dumps(j))
    with pytest.raises(ValueError, match="UserSystem 'my_link'"):
        ccmkit.load_metric(p, other, verify_points=0)
