"""The examples of examples/python run with small settings and do what they print."""
import os
import subprocess
import sys

from conftest import SOURCE_DIR

EXAMPLES = SOURCE_DIR / "examples" / "python"


def run_example(name, *args):
    env = dict(os.environ, MPLBACKEND="Agg")
    p = subprocess.run([sys.executable, str(EXAMPLES / name), "--quick", *args], env=env, capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
    return p.stdout


def test_contraction_validation_example(tmp_path):
    fig = tmp_path / "cv.png"
    out = run_example("contraction_validation.py", "--out", str(fig))
    assert fig.stat().st_size > 10000
    assert "CCM 100 %" in out


def test_user_system_synthesis_example(tmp_path):
    metric = tmp_path / "flex.json"
    out = run_example("user_system_synthesis.py", "--out", str(metric))
    assert metric.exists() and "compiled model re-check: passed = True" in out
    assert "[synthesize]" in out  # progress lines were reported


def test_examples_are_short():
    for p in EXAMPLES.glob("*.py"):
        assert len(p.read_text().splitlines()) < 80, p
