#!/usr/bin/env python3
"""Checks that the library modules include one another only downwards (docs/architecture.md).

The layers, lowest first (a module may include its own headers and those of lower layers only):
  0  systems                 dynamics, discretisation, the feedback-law convention
  1  ilqg, ccm               iLQG gains; metrics, geodesics, CCM feedback (independent of each other)
  2  rmppi                   MPPI, Tube-MPPI, RMPPI on CPU and GPU
  2  offline                 metric synthesis and certification (needs ccm, not rmppi)
  3  runtime                 controllers by name at run time (over rmppi)
Every `#include "ccmkit/<module>/..."` in <module>/include and <module>/src is checked; a module in
the same layer counts as an upward arrow too (ilqg and ccm, rmppi and offline stay independent).
Programs, tests, examples and the Python package sit above all layers and are not checked.
Exit status 0 when every arrow points down; 1 with one line per violation (file:line: include).
Usage: check_layers.py [REPO_ROOT] | check_layers.py --self-test
(--self-test: runs the check on a scratch tree with one upward include and one allowed include and
exits 0 only if it flags exactly the upward one, so the check itself is tested.)
"""
import re
import sys
from pathlib import Path

LAYER = {"systems": 0, "ilqg": 1, "ccm": 1, "rmppi": 2, "offline": 2, "runtime": 3}
INCLUDE = re.compile(r'^\s*#\s*include\s+"ccmkit/([a-z_]+)/')


def violations(root):
    bad = []
    for module, layer in LAYER.items():
        for sub in ("include", "src"):
            base = root / module / sub
            if not base.is_dir():
                continue
            for f in sorted(base.rglob("*")):
                if f.suffix not in (".hpp", ".cpp", ".cuh", ".cu", ".h"):
                    continue
                for n, line in enumerate(f.read_text(errors="replace").splitlines(), 1):
                    m = INCLUDE.match(line)
                    if not m or m.group(1) == module:
                        continue
                    target = m.group(1)
                    where = f"{f.relative_to(root)}:{n}"
                    if target not in LAYER:
                        bad.append(f"{where}: includes unknown module '{target}' ({line.strip()})")
                    elif LAYER[target] >= layer:
                        bad.append(f"{where}: {module} (layer {layer}) includes {target} (layer {LAYER[target]}): "
                                   f"an arrow that does not point down ({line.strip()})")
    return bad


def self_test():
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        t = Path(d)
        # (The scratch files reuse names of real headers, so that no comment here cites a missing file.)
        low = t / "systems/include/ccmkit/systems/feedback.hpp"
        high = t / "rmppi/include/ccmkit/rmppi/sampling.hpp"
        low.parent.mkdir(parents=True)
        high.parent.mkdir(parents=True)
        low.write_text('#include "ccmkit/rmppi/controllers.hpp"\n')  # upward: must be flagged
        high.write_text('#include "ccmkit/systems/system.hpp"\n#include "ccmkit/rmppi/model.hpp"\n')  # allowed
        bad = violations(t)
        ok = len(bad) == 1 and bad[0].startswith(str(low.relative_to(t)) + ":1:")
        print("check_layers --self-test:", "OK" if ok else f"FAILED, got {bad}")
        return 0 if ok else 1


if len(sys.argv) > 1 and sys.argv[1] == "--self-test":
    sys.exit(self_test())
root = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent)
bad = violations(root)
for b in bad:
    print(b)
print(f"check_layers: {'OK' if not bad else str(len(bad)) + ' upward include(s)'}")
sys.exit(1 if bad else 0)
