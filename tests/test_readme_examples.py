"""The front page's two examples print what README.md says they print.

README.md shows one Python example and one command-line example, each followed by its output. Each is
run here as written, in a fresh process from the repository root, and its output compared with the
README's text by the notebooks' rule (the same words, integers exactly, other numbers within 1e-4 relative
or one unit of the last printed digit). The physics of both scenes is pinned against the NumPy reference
elsewhere: figure 3(a) by tests/test_claims_accuracy.py, Γ = 1.5 (figure 3(c)) by tests/test_figure3.py.
"""

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from test_notebooks import compare_text

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()


def example_after(heading: str, language: str) -> tuple[str, str]:
    """The first ``language`` code block under ``heading`` and the ``text`` block that follows it."""
    section = README.split(f"\n{heading}\n", 1)[1].split("\n## ", 1)[0]
    match = re.search(rf"```{language}\n(.*?)```\s*```text\n(.*?)```", section, re.DOTALL)
    assert match, f"README.md {heading}: no {language} block followed by its output"
    return match.group(1), match.group(2)


def run(args: list[str]) -> str:
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


def test_python_example_prints_its_stated_output():
    code, stated = example_after("## Python", "python")
    assert compare_text(stated, run([sys.executable, "-c", code])) == []


def test_command_line_example_prints_its_stated_output():
    command, stated = example_after("## Command line", "bash")
    args = shlex.split(command.strip())
    assert args[0] == "rippljax", command
    assert compare_text(stated, run([sys.executable, "-m", "rippljax", *args[1:]])) == []


@pytest.mark.parametrize("claim", ["λ = 232.0 nm, A = 1.267 nm"])
def test_figure_caption_matches_the_python_example(claim):
    """The figure's caption quotes the Python example's figure-3(a) numbers."""
    _, stated = example_after("## Python", "python")
    assert claim in README and claim in stated
