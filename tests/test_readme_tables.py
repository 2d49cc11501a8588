"""The measured tables of README.md and docs/ are the benchmarks' results files (benchmarks/readme_tables.py)."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "benchmarks" / "readme_tables.py"


def _module():
    spec = importlib.util.spec_from_file_location("readme_tables", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_matches_results():
    """A README or docs table that differs from benchmarks/results fails: rerun readme_tables.py."""
    proc = subprocess.run([sys.executable, str(SCRIPT), "--check"], capture_output=True, text=True, cwd=ROOT,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("page, table_ids", [
    ("README.md", ("accuracy-presets",)),
    ("docs/sections/benchmarks.md", ("line", "line-baseline", "sweep", "fit", "afm-summary")),
    ("docs/sections/accuracy.md", ("accuracy-presets",)),
    ("docs/model.md", ("regimes",)),
])
def test_pages_have_the_benchmark_blocks(page, table_ids):
    """The front page's speed-and-accuracy table, the benchmarks and accuracy pages' tables, the model's regimes table."""
    text = (ROOT / page).read_text()
    for table_id in table_ids:
        assert f"<!-- table: {table_id} -->" in text


def _results(tmp_path, body="| a |\n|---|\n| 1 |"):
    results = tmp_path / "results"
    results.mkdir()
    (results / "x.md").write_text(f"# x\n\n<!-- table: t -->\n{body}\n<!-- /table -->\n")
    (results / "x.json").write_text(json.dumps({"tables": {"t": body}}))
    return results


def test_check_fails_on_a_stale_block_and_the_rewrite_fixes_it(tmp_path):
    rt = _module()
    results = _results(tmp_path)
    doc = tmp_path / "doc.md"
    doc.write_text("intro\n<!-- table: t -->\n| a |\n|---|\n| 0 |\n<!-- /table -->\nafter\n")
    assert rt.main(["--check", "--results", str(results), str(doc)]) == 1
    assert rt.main(["--results", str(results), str(doc)]) == 0
    assert doc.read_text() == "intro\n<!-- table: t -->\n| a |\n|---|\n| 1 |\n<!-- /table -->\nafter\n"
    assert rt.main(["--check", "--results", str(results), str(doc)]) == 0


@pytest.mark.parametrize("problem", ["unknown block", "hand-edited results"])
def test_errors_exit_2(tmp_path, problem):
    rt = _module()
    results = _results(tmp_path)
    doc = tmp_path / "doc.md"
    doc.write_text("<!-- table: t -->\n<!-- /table -->\n")
    if problem == "unknown block":
        doc.write_text("<!-- table: nowhere -->\n<!-- /table -->\n")
    else:
        (results / "x.md").write_text("<!-- table: t -->\n| a |\n|---|\n| 2 |\n<!-- /table -->\n")
    assert rt.main(["--check", "--results", str(results), str(doc)]) == 2
