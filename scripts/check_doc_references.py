#!/usr/bin/env python3
"""Checks that no comment or document in the repository cites a file that is not in the repository.

Scans every tracked text file (sources, CMake files, scripts, Markdown) for
  * citations of files that only ever lived outside the project (REFERENCE.md, ../shared/...), and
  * path-like tokens naming a source, header, script or document (e.g. `rmppi/settings.hpp`,
    docs/models.md), which must match a tracked file: the token must equal a tracked path or be a
    suffix of one at a '/' boundary (so `ccmkit/rmppi/settings.hpp` and `settings.hpp` both match
    rmppi/include/ccmkit/rmppi/settings.hpp).
Files that programs write at run time (reports, CSV) are not checked: only the extensions below.
Exit status 0 when clean; 1 with one line per stale citation (file:line: token) otherwise.
Usage: check_doc_references.py [REPO_ROOT]
"""
import re
import subprocess
import sys
from pathlib import Path

root = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent)
try:
    tracked = subprocess.run(["git", "-C", str(root), "ls-files", "-co", "--exclude-standard"],
                             check=True, capture_output=True, text=True).stdout.split()
except (OSError, subprocess.CalledProcessError) as e:
    print(f"check_doc_references: skipped, {root} is not a git checkout ({e})")
    sys.exit(77)
tracked_set = set(tracked)
suffixes = set()
for p in tracked:
    parts = p.split("/")
    for i in range(len(parts)):
        suffixes.add("/".join(parts[i:]))

SCANNED = (".hpp", ".cpp", ".cu", ".cuh", ".h", ".txt", ".cmake", ".sh", ".py", ".md", ".json.in", ".in")
CITED_EXT = r"(?:hpp|cpp|cuh|cu|h|cmake|sh|py|md)"
token_re = re.compile(r"(?<![\w./$<{-])((?:\.\./|\./)?[A-Za-z0-9_][A-Za-z0-9_.\-]*(?:/[A-Za-z0-9_.\-]+)*\." + CITED_EXT + r")(?![\w/])")
forbidden_re = re.compile(r"REFERENCE\.md|\.\./shared/")
# Files the programs or the build write (not sources): their names may appear in reports and READMEs.
GENERATED = {"report.md", "index.md", "racing_report.md", "summary.md", "bench_rmppi_gpu.md", "ccmkitConfig.cmake"}
# Third-party headers named in comments (installed packages, not part of the repository).
EXTERNAL = {"catch2/catch.hpp", "CLI/CLI.hpp", "nlohmann/json.hpp", "xsimd/xsimd.hpp", "dsdp/dsdp5.h", "sdpa_call.h", "cuda_runtime.h", "unistd.h", "sys/wait.h",
            "test/include/test/common.hpp"}  # the last: a file of ACDSLab/MPPI_Paper_Example_Code

problems = []
for rel in tracked:
    if not rel.endswith(SCANNED) or rel == "scripts/check_doc_references.py":
        continue
    path = root / rel
    try:
        text = path.read_text(encoding="utf-8")
    except (UnicodeDecodeError, FileNotFoundError):
        continue
    for lineno, line in enumerate(text.splitlines(), 1):
        if re.match(r"\s*#\s*include\s*<", line):
            continue  # system and third-party headers
        if forbidden_re.search(line):
            problems.append(f"{rel}:{lineno}: cites a file outside the repository: {line.strip()[:100]}")
        for m in token_re.finditer(line):
            tok = m.group(1)
            if "://" in line[max(0, m.start() - 10):m.start()] or tok.startswith("http"):
                continue
            name = tok.split("/")[-1]
            if name in GENERATED or tok in EXTERNAL or name.startswith("."):
                continue
            clean = tok[2:] if tok.startswith("./") else tok
            if clean in tracked_set or clean in suffixes:
                continue
            # relative to the citing file's directory (../x.md, sibling files)
            rel_to_file = (Path(rel).parent / clean)
            try:
                norm = str(rel_to_file.resolve().relative_to(root.resolve())) if rel_to_file.is_absolute() else \
                    str((root / rel_to_file).resolve().relative_to(root.resolve()))
            except ValueError:
                norm = ""
            if norm in tracked_set:
                continue
            problems.append(f"{rel}:{lineno}: cites '{tok}', which is not in the repository")

for p in problems:
    print(p)
if problems:
    print(f"check_doc_references: {len(problems)} stale citation(s)")
    sys.exit(1)
print(f"check_doc_references: {len(tracked)} files, no stale citation")
