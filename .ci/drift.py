"""Checks that the manual says what the code has: every trajectory-CSV column a page names
(a backticked name in a clause about the CSV's columns) is one of `record::csv::COLUMNS`, and
every Python docstring's `plant` argument names exactly the plants there are (`PlantKind`).
Exit 1 with each drift named by its file and what it names."""

import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), *sorted(ROOT.glob("crates/*/*.md")),
         *sorted(ROOT.glob("deploy/**/*.md")), *sorted(ROOT.glob("examples/**/*.md"))]
DOCSTRINGS = [*sorted((ROOT / "python" / "cubli").glob("*.py")), *sorted((ROOT / "python" / "cubli").glob("*.pyi"))]
# A clause about the trajectory CSV's columns (trials.csv has columns of its own).
ABOUT_COLUMNS = re.compile(r"CSV's|\bCSV columns?\b|\bcolumns?\b")
NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


def csv_columns(source: str) -> set:
    """The column names `src/record/csv.rs` defines, `col("name", ...)`."""
    return set(re.findall(r'\bcol\("([^"]+)"', source))


def plant_names(source: str) -> set:
    """The names `PlantKind::name` gives, from `src/plant/mod.rs`."""
    body = source[source.index("pub fn name(self)"):]
    body = body[: body.index("\n    }\n")]
    return set(re.findall(r'PlantKind::\w+ => "([^"]+)"', body))


def clauses(markdown: str):
    """The clauses of a page's prose (code blocks left out), each on one line."""
    text = re.sub(r"```.*?```", "", markdown, flags=re.S)
    for para in re.split(r"\n\s*\n", text):
        flat = " ".join(para.split())
        yield from re.split(r"(?<=[.;:!?])\s+|\s+\|\s+|[()]", flat)


def unknown_columns(markdown: str, columns: set) -> list:
    """Backticked names in clauses about CSV columns that are not columns."""
    out = []
    for clause in clauses(markdown):
        bare = re.sub(r"`[^`]*`", "", clause)
        if "trials" in bare or not ABOUT_COLUMNS.search(bare):
            continue
        out.extend(t for t in re.findall(r"`([^`]+)`", clause) if NAME.fullmatch(t) and t not in columns)
    return out


def plant_drift(python: str, plants: set) -> list:
    """For each docstring's `plant:` argument: the names it gives that are no plant, and the
    plants it leaves out."""
    out = []
    lines = python.splitlines()
    for k, line in enumerate(lines):
        m = re.match(r"^(\s*)plant: (.*)$", line)
        if not m or "Optional" in line:
            continue
        indent, entry = len(m.group(1)), [m.group(2)]
        for more in lines[k + 1:]:
            if not more.strip() or len(more) - len(more.lstrip()) <= indent:
                break
            entry.append(more.strip())
        named = set(re.findall(r'``"([^"]+)"``', " ".join(entry)))
        out.extend(f"line {k + 1}: {n!r} is no plant" for n in sorted(named - plants))
        out.extend(f"line {k + 1}: leaves out {p!r}" for p in sorted(plants - named))
    return out


def main() -> int:
    columns = csv_columns((ROOT / "src" / "record" / "csv.rs").read_text())
    plants = plant_names((ROOT / "src" / "plant" / "mod.rs").read_text())
    if len(columns) < 10 or len(plants) < 2:
        print(f"drift.py: read {len(columns)} CSV columns and {len(plants)} plants: the sources moved", file=sys.stderr)
        return 1
    drift = []
    for page in PAGES:
        for name in unknown_columns(page.read_text(), columns):
            drift.append(f"{page.relative_to(ROOT)}: names a CSV column `{name}` that record::csv::COLUMNS does not have")
    for file in DOCSTRINGS:
        for why in plant_drift(file.read_text(), plants):
            drift.append(f"{file.relative_to(ROOT)}: the plant argument, {why}")
    for d in drift:
        print(d, file=sys.stderr)
    return 1 if drift else 0


if __name__ == "__main__":
    sys.exit(main())
