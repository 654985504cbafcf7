#!/usr/bin/env python3
"""Rules of the source tree that a compiler does not check (docs/ARCHITECTURE.md, "Errors" and "Build").

1. Every error a library throws names its file, its option or its input: no `Error("", ...)` in
   the library folders (core/error.hpp's InputName names an in-memory input). The one exception
   is lipbench::Interrupted, which is about no input.
2. Libraries name options, not a front end's flags: no throw, and no `\\throw` comment, in the
   library folders spells a command-line flag ("--pred-units"); they write option_ref("pred_units").
3. Every test file wraps its body in `namespace LIPBENCH_UNITY_ID {` (its names stay its own in a
   unity build, tests/CMakeLists.txt).
4. No Catch test name holds a ';': ctest's list splits there and runs two tests that do not exist.

    source_rules.py SOURCE_DIR     exit 0 when the tree keeps every rule, 1 with one line per breach

Before the tree, each rule is run on lines that break it and on lines that keep it, so that a rule
that has stopped matching anything fails here rather than passing forever.
"""
import pathlib
import re
import sys

LIBRARIES = ["core", "io", "metrics", "baselines", "runner", "reports", "preprocess", "pipeline"]
EMPTY_NAME = re.compile(r'\b[A-Za-z]*Error\(\s*""')
FLAG_TEXT = re.compile(r'"[^"\n]*(?<![A-Za-z0-9-])--[a-z][a-z0-9-]*')
ALLOWED_EMPTY = "Interrupted() : Error(\"\", \"interrupted\") {}"


def empty_name_breaches(lines):
    return [i for i, line in enumerate(lines, 1)
            if EMPTY_NAME.search(line) and ALLOWED_EMPTY not in line]


def flag_breaches(lines):
    out = []
    for i, line in enumerate(lines, 1):
        if ("throw " in line or "\\throw" in line) and FLAG_TEXT.search(line):
            out.append(i)
    return out


def unity_breach(text):
    return "namespace LIPBENCH_UNITY_ID {" not in text


TEST_NAME = re.compile(r'TEST_CASE\(\s*"((?:[^"\\]|\\.)*)"')


def semicolon_names(text):
    return [m.group(1) for m in TEST_NAME.finditer(text) if ";" in m.group(1)]


def self_test():
    bad = ['  throw InputError("", "no frames to score");',
           '    throw lipbench::FormatError("", "x");',
           '  if (k) throw OptionError("pred_units", "pass --pred-units mm");',
           '/// \\throw InputError(flag, "needs --protocol NAME")']
    good = ['  throw InputError(InputName("sequence"), "no frames to score");',
            '  throw OptionError("pred_units", "pass " + option_ref("pred_units") + " mm");',
            '  ' + ALLOWED_EMPTY,
            '  throw FormatError(path, "value -- 3 is negative");',
            '  std::string cmd = "lipbench eval --data D";  // not an error']
    assert empty_name_breaches(bad[:2]) == [1, 2], "rule 1 misses an empty file name"
    assert flag_breaches(bad[2:]) == [1, 2], "rule 2 misses a flag in a throw"
    assert empty_name_breaches(good) == [], "rule 1 flags a named error"
    assert flag_breaches(good) == [], "rule 2 flags a line without a flag"
    assert unity_breach("TEST_CASE(\"x\") {}") and not unity_breach("namespace LIPBENCH_UNITY_ID {  // x\n}")
    assert semicolon_names('TEST_CASE("a; b", "[x]") {}\nTEST_CASE("c, d", "[x]")') == ["a; b"], "rule 4"


def main():
    root = pathlib.Path(sys.argv[1])
    self_test()
    breaches = []
    sources = sorted(p for d in LIBRARIES for p in (root / d).rglob("*") if p.suffix in (".cpp", ".hpp"))
    if len(sources) < 50:
        sys.exit("source_rules.py: only %d library sources under %s: not the source tree" % (len(sources), root))
    for p in sources:
        lines = p.read_text(encoding="utf-8").splitlines()
        rel = p.relative_to(root)
        for i in empty_name_breaches(lines):
            breaches.append("%s:%d: an error with an empty file name (name the file, the option or the input: "
                            "InputName): %s" % (rel, i, lines[i - 1].strip()))
        for i in flag_breaches(lines):
            breaches.append("%s:%d: a library error spells a command-line flag (write option_ref(\"name\")): %s"
                            % (rel, i, lines[i - 1].strip()))
    tests = sorted((root / "tests").rglob("*_test.cpp"))
    for p in tests:
        text = p.read_text(encoding="utf-8")
        if unity_breach(text):
            breaches.append("%s: no `namespace LIPBENCH_UNITY_ID {` around the file's body" % p.relative_to(root))
        for name in semicolon_names(text):
            breaches.append("%s: the test name '%s' holds a ';' (ctest splits it)" % (p.relative_to(root), name))
    for b in breaches:
        print(b)
    print("source rules: %d library sources, %d test files, %d breaches" % (len(sources), len(tests), len(breaches)))
    sys.exit(1 if breaches else 0)


if __name__ == "__main__":
    main()
