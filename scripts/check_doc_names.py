#!/usr/bin/env python3
"""Checks that the code names in a document exist in the code (docs/architecture.md by default).

Every `backticked` span of the document is read as one of:
  - a path (contains '/' or ends in .hpp .cpp .cuh .cu .py .md .sh): it must exist relative to the
    repository root, or as a public header <module>/include/ccmkit/<path> (how the docs abbreviate
    `rmppi/sampling.hpp`), or as a file of that name anywhere in the source tree;
  - a code name: `name`, `name()`, `name(args)`, `Class::member`, `Name<T, ...>`,
    `ns::Name::member()`: each identifier part must be defined or used as a word in the sources
    (*.hpp *.cpp *.cuh *.cu *.py CMakeLists.txt), and for `A::b` the member b must appear, followed
    by '(' or as a declaration, in a file that also names A;
  - anything else (flags like -mavx2, expressions, prose in backticks) is skipped.
Names defined only in the document itself are what this test exists to catch (a phase table that
names `Rmppi::propagate` when the function is `propagate_nominal`).
Exit status 0 when every name exists; 1 with one line per missing name.
Usage: check_doc_names.py [REPO_ROOT [DOC ...]] | check_doc_names.py --self-test
(--self-test: a scratch tree with one existing and one missing name; exits 0 only if exactly the
missing one is reported, so the check itself is tested.)
"""
import re
import sys
import tempfile
from pathlib import Path

SOURCE_SUFFIXES = {".hpp", ".cpp", ".cuh", ".cu", ".h", ".py"}
PATH_SUFFIXES = (".hpp", ".cpp", ".cuh", ".cu", ".py", ".md", ".sh", ".json", ".txt")
IDENT = r"[A-Za-z_][A-Za-z0-9_]*"
# ns::Name<...>::member(...)  -- template arguments and call arguments are ignored
CODE_NAME = re.compile(rf"^(?:{IDENT}::)*{IDENT}(?:<[^`]*?>)?(?:::{IDENT})*(?:\([^`]*\))?$")
SKIP_DIRS = {"build", ".git", "third_party", "shared"}
# Words that are not code names even when they look like identifiers (document vocabulary).
EXTERNAL = {"std", "xsimd", "Eigen", "CLI", "nlohmann", "py", "pybind11", "Ipopt", "thrust", "cub"}
KEYWORDS = {"true", "false", "nullptr", "auto", "const", "int", "float", "double", "void", "template",
            "class", "struct", "typename", "S", "T", "L", "M", "C", "P", "Exec", "x", "u", "c", "a", "b"}


def source_files(root):
    for f in root.rglob("*"):
        if any(part in SKIP_DIRS or part.startswith("build") for part in f.relative_to(root).parts[:-1]):
            continue
        if f.is_file() and (f.suffix in SOURCE_SUFFIXES or f.name == "CMakeLists.txt"):
            yield f


def path_exists(root, p):
    p = p.rstrip("/")
    if (root / p).exists():
        return True
    parts = p.split("/")
    if len(parts) >= 2 and (root / parts[0] / "include" / "ccmkit" / p).exists():
        return True
    name = parts[-1]
    return any(f.name == name for f in root.rglob(name) if "build" not in f.parts[0])


def spans(doc_text):
    # `...` spans outside fenced code blocks (``` ... ```)
    text = re.sub(r"```.*?```", "", doc_text, flags=re.S)
    return re.findall(r"`([^`\n]+)`", text)


def member_exists(texts, owner, member):
    """`owner::member` exists: a namespace owner holds a class, enum, alias or function `member`; a
    class owner's defining file has a function `member(` or a data member declared at class scope
    (two-space indentation, this code base's style: locals of member functions sit deeper)."""
    m = re.escape(member)
    if any(re.search(rf"\bnamespace\s+(?:{IDENT}::)*{re.escape(owner)}\b", t) for t in texts.values()):
        pat = re.compile(rf"\b(?:class|struct|enum(?:\s+class)?|using)\s+{m}\b|\b{m}\s*(?:<[^;{{]*>)?\s*\(")
        return any(pat.search(t) for t in texts.values())
    fn = re.compile(rf"\b{m}\s*(?:<[^;{{]*>)?\s*\(")
    field = re.compile(rf"^  (?! )[A-Za-z_][\w:<>, *&]*\s+{m}\s*(?:=[^;]*|\{{[^}}]*\}})?;", re.M)
    enumerator = re.compile(rf"^\s+{m}\s*(?:=[^,]*)?,?\s*(?://.*)?$", re.M)
    defines = re.compile(rf"\b(?:class|struct)\s+{re.escape(owner)}\b")
    enum_defines = re.compile(rf"\benum\s+(?:class\s+)?{re.escape(owner)}\b")
    return any((defines.search(t) and (fn.search(t) or field.search(t))) or
               (enum_defines.search(t) and enumerator.search(t)) for t in texts.values())


def check(root, docs):
    texts = {f: f.read_text(errors="replace") for f in source_files(root)}
    corpus = "\n".join(texts.values())
    words = set(re.findall(IDENT, corpus))
    missing = []
    for doc in docs:
        for span in sorted(set(spans(doc.read_text(errors="replace")))):
            s = span.strip()
            if "/" in s or s.endswith(PATH_SUFFIXES):
                if " " in s or s.startswith("-"):
                    continue
                if not path_exists(root, s):
                    missing.append(f"{doc.name}: path `{s}` does not exist")
                continue
            if not CODE_NAME.match(s):
                continue
            head = re.sub(r"\(.*\)$", "", s)          # drop call arguments
            head = re.sub(r"<.*>", "", head)           # drop template arguments
            parts = [p for p in head.split("::") if p]
            if not parts or all(p in KEYWORDS for p in parts) or parts[0] in EXTERNAL:
                continue
            absent = [p for p in parts if p not in KEYWORDS and p not in words]
            if absent:
                missing.append(f"{doc.name}: `{s}`: {', '.join(absent)} not found in the sources")
                continue
            if len(parts) >= 2:
                owner, member = parts[-2], parts[-1]
                if not member_exists(texts, owner, member):
                    missing.append(f"{doc.name}: `{s}`: {owner} has no member {member}")
    return missing


def self_test():
    with tempfile.TemporaryDirectory() as d:
        root = Path(d)
        (root / "rmppi" / "include" / "ccmkit" / "rmppi").mkdir(parents=True)
        (root / "rmppi" / "include" / "ccmkit" / "rmppi" / "controllers.hpp").write_text(
            "namespace ccmkit::rmppi {\nclass Rmppi {\n  void propagate_nominal(int x);\n  int step_count;\n"
            "  void step() {\n    const bool propagate = true;\n  }\n};\n}\n")
        # (the fixture's names are assembled so that check_doc_references.py does not read them as
        # citations of files of this repository)
        missing_header = "rmppi/" + "missing" + ".hpp"
        doc = root / ("doc" + ".md")
        doc.write_text("The step calls `Rmppi::propagate_nominal()` and `Rmppi::propagate` (a local there, not a "
                       "member), counts `Rmppi::step_count`, lives in `rmppi::Rmppi` "
                       "(see `rmppi/controllers.hpp`, `" + missing_header + "`, flag `-mavx2`).\n")
        found = check(root, [doc])
        expected = {"`Rmppi::propagate`", "`" + missing_header + "`"}
        ok = len(found) == 2 and all(any(e in line for line in found) for e in expected)
        print("\n".join(found))
        print("self-test", "passed" if ok else "FAILED")
        return 0 if ok else 1


def main(argv):
    if argv[1:2] == ["--self-test"]:
        return self_test()
    root = Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parents[1]
    docs = [Path(a) for a in argv[2:]] or [root / "docs" / "architecture.md"]
    missing = check(root, docs)
    for line in missing:
        print(line)
    print(f"{len(missing)} missing name(s) in {', '.join(d.name for d in docs)}")
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
