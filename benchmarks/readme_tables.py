"""Regenerate the measured tables of README.md and docs/ from benchmarks/results, or check that they match.

    python benchmarks/readme_tables.py           # rewrite the marked blocks in place
    python benchmarks/readme_tables.py --check   # exit 1 if a block differs from its results file

The benchmarks write each table into ``benchmarks/results/<name>.md`` inside a
marked block, ``<!-- table: ID -->`` … ``<!-- /table -->`` (and the same markdown
into ``<name>.json``'s ``tables``). A document that shows a measured table holds
an empty or stale block with the same ID; this script replaces the block's
contents with the results file's, so every number in those tables has one
origin. Targets: README.md, docs/*.md and docs/sections/*.md (files without
blocks are left alone), or the files given.

Exit codes: 0 up to date (or rewritten); 1 ``--check`` found a stale block;
2 a block names a table no results file has, a table is defined twice, or a
results .md disagrees with its .json (a hand-edited results file).
"""

from __future__ import annotations

import argparse
import difflib
import json
import re
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"

BLOCK = re.compile(r"(<!-- table: (?P<id>[A-Za-z0-9_.-]+) -->\n)(?P<body>.*?)(<!-- /table -->)", re.DOTALL)


class TableError(Exception):
    """A block without a source, a table defined twice, or results files that disagree."""


def default_targets(root=ROOT):
    docs = root / "docs"
    return [root / "README.md", *sorted(docs.glob("*.md")), *sorted((docs / "sections").glob("*.md"))]


def results_tables(results_dir=RESULTS):
    """``{table_id: markdown}`` from every results .md, checked against its .json where there is one."""
    tables, origin = {}, {}
    for md in sorted(Path(results_dir).glob("*.md")):
        text = md.read_text()
        from_json = None
        js = md.with_suffix(".json")
        if js.exists():
            try:
                from_json = json.loads(js.read_text()).get("tables")
            except json.JSONDecodeError as error:
                raise TableError(f"{js}: not JSON ({error})") from error
        for m in BLOCK.finditer(text):
            table_id, body = m.group("id"), m.group("body").strip()
            if table_id in tables:
                raise TableError(f"table {table_id!r} is defined in both {origin[table_id].name} and {md.name}")
            if from_json is not None and (from_json.get(table_id) or "").strip() != body:
                raise TableError(f"{md.name}: table {table_id!r} differs from {js.name} (edit neither by hand; "
                                 "rerun the benchmark)")
            tables[table_id], origin[table_id] = body, md
    return tables


def render(text, tables, name="document"):
    """``text`` with every block's contents replaced by its table; TableError for an unknown ID."""
    def replace(m):
        table_id = m.group("id")
        if table_id not in tables:
            raise TableError(f"{name}: block {table_id!r} has no table in benchmarks/results "
                             f"(known: {', '.join(sorted(tables)) or 'none'})")
        return f"{m.group(1)}{tables[table_id]}\n{m.group(4)}"

    return BLOCK.sub(replace, text)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("files", nargs="*", type=Path, help="documents to update [README.md, docs/*.md, docs/sections/*.md]")
    parser.add_argument("--check", action="store_true", help="change nothing; exit 1 if a block is stale")
    parser.add_argument("--results", type=Path, default=RESULTS, help="the results directory [benchmarks/results]")
    args = parser.parse_args(argv)
    try:
        tables = results_tables(args.results)
        stale = 0
        for path in args.files or default_targets():
            text = path.read_text()
            if not BLOCK.search(text):
                continue
            new = render(text, tables, path.name)
            if new == text:
                continue
            if args.check:
                stale += 1
                diff = difflib.unified_diff(text.splitlines(), new.splitlines(), str(path), "from benchmarks/results",
                                            lineterm="", n=0)
                print("\n".join(list(diff)[:40]), file=sys.stderr)
            else:
                path.write_text(new)
                print(f"updated {path}", file=sys.stderr)
    except TableError as error:
        print(f"readme_tables: {error}", file=sys.stderr)
        return 2
    if stale:
        print(f"readme_tables: {stale} file(s) differ from benchmarks/results; run python benchmarks/readme_tables.py",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
