#!/usr/bin/env python3
"""Keeps the house in shape: no Rust file over 700 lines and no function over 100 in src/,
crates/ and python/src/ (a function's lines from its `fn` to its closing brace, counted by
brace depth outside strings and comments); no import circle between the files or folders of
one folder of any crate (see modgraph.py); and the simulator's data flowing one way, scene ->
simulation -> recorders (see FLOW). Prints each offender and exits 1 if there is one."""

import pathlib
import re
import sys

import modgraph

FILE_LINES, FN_LINES = 700, 100
# The crates whose module graphs are checked: (source folder, root file).
CRATES = [
    ("src", "lib.rs"),
    ("crates/cubli-control/src", "lib.rs"),
    ("crates/cubli-protocol/src", "lib.rs"),
    ("python/src", "lib.rs"),
    ("firmware/src", "main.rs"),
]
# Arrows against the simulator's data flow (scene -> simulation -> recorders): the loop knows
# neither the scene file nor what observes it, and the scene and the recorders meet only in
# the loop's types, never in each other's.
FLOW = [("sim", "scene"), ("sim", "record"), ("scene", "record"), ("record", "scene")]
FN = re.compile(r"\s*(pub(\([^)]*\))?\s+)?(const\s+)?(unsafe\s+)?fn\s+(\w+)")


def code(line: str) -> str:
    line = re.sub(r'"([^"\\]|\\.)*"', '""', line)
    line = re.sub(r"'([^'\\]|\\.)'", "''", line)
    return line.split("//", 1)[0]


def long_functions(lines):
    for i, line in enumerate(lines):
        m = FN.match(line)
        if not m or line.strip().startswith("//"):
            continue
        depth, started = 0, False
        for j in range(i, len(lines)):
            text = code(lines[j])
            for ch in text:
                if ch == "{":
                    depth, started = depth + 1, True
                elif ch == "}":
                    depth -= 1
            if started and depth <= 0:
                if j - i + 1 > FN_LINES:
                    yield i + 1, m.group(5), j - i + 1
                break
            if not started and text.rstrip().endswith(";"):
                break


def module_offences(root: pathlib.Path):
    """Each import circle in a folder and each arrow against FLOW, in words."""
    for src, root_file in CRATES:
        crate = modgraph.Crate(root / src, root_file)
        found, edges = modgraph.circles(crate)
        for folder, cycle in found:
            where = "/".join((src,) + folder)
            yield f"{where}: import circle {' -> '.join(cycle)}"
        if src != "src":
            continue
        for a, b in sorted(edges):
            if a and b and (a[0], b[0]) in FLOW:
                yield f"src/{crate.files[a].relative_to(root / src)}: imports {'::'.join(b)} (the data flows scene -> sim -> record)"


def main() -> int:
    root = pathlib.Path(__file__).resolve().parent.parent
    bad = []
    for folder in ("src", "crates", "python/src"):
        for path in sorted((root / folder).rglob("*.rs")):
            if "target" in path.parts:
                continue
            lines = path.read_text().splitlines()
            rel = path.relative_to(root)
            if len(lines) > FILE_LINES:
                bad.append(f"{rel}: {len(lines)} lines (at most {FILE_LINES})")
            for at, name, n in long_functions(lines):
                bad.append(f"{rel}:{at}: fn {name} is {n} lines (at most {FN_LINES})")
    bad.extend(module_offences(root))
    for b in bad:
        print(b)
    print(f"house: {'offenders: ' + str(len(bad)) if bad else 'every file and function within bounds'}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
