"""The notebooks: each runs from a clean kernel, and its committed outputs are those of the code as it is now.

For every ``notebooks/*.ipynb``:

- static checks (no kernel): it does not call ``matplotlib.use`` (the backend comes from the environment: the
  test sets ``MPLBACKEND=Agg``), and it imports or reaches no private name of ``rippljax`` or ``fitting`` (a
  module or attribute with a leading underscore);
- it was committed executed: every code cell has an execution count, in order 1, 2, 3, ... (one run from the
  top), and at least one code cell carries the tag ``check``;
- it executes from a clean kernel with nbclient (a cell that raises fails the test);
- staleness: the text each ``check`` cell prints to stdout in this run is compared with the committed one.
  The text between the numbers must be the same (runs of whitespace collapsed); integers must be equal;
  other numbers must agree within ``RTOL`` relative (float32 noise after 10⁴ solver steps) or within one unit
  of the last digit either side printed, whichever is larger (a number printed to 3 digits cannot be compared
  to 1e-4). A code change that moves a printed number beyond that fails until the notebook is re-executed and
  committed (``jupyter nbconvert --to notebook --execute --inplace notebooks/NAME.ipynb``).

For ``explore.ipynb`` an extra cell, run in the same kernel after the notebook, drives its callback
``explore(...)`` over a few slider settings; ``rippljax simulate --json`` with the same flags must give the same
λ (within ``RTOL``, or both null) and A (within ``RTOL`` or 1e-6 nm, float32 noise on a flat line). It also
drives the raster panel's callback ``explore_raster(...)`` for two settings; ``rippljax raster --json`` at the same
scene must give the same image λ and A (its ``image_observables``, within ``RTOL``).

The five notebooks take 3.9 min of kernel CPU in all (one at a time): 2-4 min of wall time on an idle 2-core
machine, 9 min measured on the shared one at a load of 10-12; the callback checks add six simulate and two raster
command runs.
"""

from __future__ import annotations

import ast
import json
import math
import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
IDS = [p.name for p in NOTEBOOKS]
PACKAGES = ("rippljax", "fitting")
#: Relative tolerance of the printed numbers (float32 noise level).
RTOL = 1e-4
#: Absolute tolerance of A (nm) in the callback check: a line without ripples has A at float32 noise.
A_ATOL_NM = 1e-6

# a number: optional sign, digits with an optional fraction, optional exponent (Python prints no bare ".5"); not part of a
# word (N0, x64, 1d and F530nN are text, not numbers)
NUMBER = re.compile(r"(?<![A-Za-z_\d])[-+]?(?:\d+(?:\.\d+)?)(?:[eE][-+]?\d+)?(?![A-Za-z_\d])")

#: Slider settings the explorer's callback is driven with (near the onset, both pile-up laws, a new σ, bumps).
EXPLORE_SETTINGS = [
    {},
    {"pileup": "3d"},
    {"k_N_m": 2.3},
    {"N_nm_s": 150.0, "N0_J_s": 0.9e-12, "k_N_m": 1.5, "v_um_s": 12.0},
    {"sigma_nm": 40.0, "N0_J_s": 0.5e-12},
    {"N_nm_s": 250.0, "N0_J_s": 1.5e-12, "pileup": "3d"},
]
#: Settings the raster panel's callback is driven with: lines, spacing, pattern, retrace and the scene's sliders.
EXPLORE_RASTER_SETTINGS = [
    {"n_lines": 16, "spacing_nm": 40.0, "pattern": "zigzag"},
    {"n_lines": 8, "spacing_nm": 75.0, "retrace": True, "N_nm_s": 120.0, "k_N_m": 1.8, "sigma_nm": 40.0},
]
EXPLORE_CELL = f"""
import json as json_for_test
settings_for_test = {EXPLORE_SETTINGS!r}
raster_settings_for_test = {EXPLORE_RASTER_SETTINGS!r}
print("EXPLORE_CHECK " + json_for_test.dumps({{"length_um": LENGTH_UM,
      "results": [dict(setting=s, result=explore(**s)) for s in settings_for_test],
      "raster": [dict(setting=s, result=explore_raster(**s)) for s in raster_settings_for_test]}}))
"""


# --------------------------------------------------------------------------- static checks
def code_sources(notebook):
    return [cell.source for cell in notebook.cells if cell.cell_type == "code"]


def parse_cell(source: str) -> ast.Module:
    # IPython magics and shell lines are not Python; the notebooks use none, but parse around them
    lines = ["" if line.lstrip().startswith(("%", "!")) else line for line in source.splitlines()]
    return ast.parse("\n".join(lines))


def attribute_chain(node):
    """(root name, [attributes]) of a.b.c, or None when the root is not a plain name."""
    attrs = []
    while isinstance(node, ast.Attribute):
        attrs.append(node.attr)
        node = node.value
    return (node.id, attrs[::-1]) if isinstance(node, ast.Name) else None


def private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def violations(sources) -> list[str]:
    """matplotlib.use calls, %matplotlib magics and private names of rippljax/fitting, over a notebook's cells."""
    found = []
    package_names, matplotlib_names = set(), set()
    trees = []
    for source in sources:
        for line in source.splitlines():
            if line.lstrip().startswith("%matplotlib"):
                found.append(f"magic {line.strip()!r} (the backend comes from MPLBACKEND)")
        trees.append(parse_cell(source))
    for tree in trees:
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    parts = alias.name.split(".")
                    if parts[0] in PACKAGES:
                        if any(private(p) for p in parts):
                            found.append(f"import {alias.name}")
                        package_names.add(alias.asname or parts[0])
                    if parts[0] == "matplotlib" and len(parts) == 1:
                        matplotlib_names.add(alias.asname or "matplotlib")
            elif isinstance(node, ast.ImportFrom) and node.module:
                parts = node.module.split(".")
                if parts[0] in PACKAGES:
                    if any(private(p) for p in parts):
                        found.append(f"from {node.module} import ...")
                    for alias in node.names:
                        if private(alias.name):
                            found.append(f"from {node.module} import {alias.name}")
                        package_names.add(alias.asname or alias.name)
                if node.module == "matplotlib" and any(alias.name == "use" for alias in node.names):
                    found.append("from matplotlib import use")
    for tree in trees:
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute):
                chain = attribute_chain(node)
                if chain and chain[0] in package_names and any(private(a) for a in chain[1]):
                    found.append(f"{chain[0]}.{'.'.join(chain[1])}")
            if isinstance(node, ast.Call):
                chain = attribute_chain(node.func)
                if chain and chain[0] in matplotlib_names and chain[1] == ["use"]:
                    found.append(f"{chain[0]}.use(...)")
    return sorted(set(found))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_notebook_uses_public_api_and_no_backend_switch(path):
    import nbformat  # the test extra: a missing one fails the run

    notebook = nbformat.read(path, as_version=4)
    assert violations(code_sources(notebook)) == []


def test_static_check_catches_what_it_should():
    bad = ["import matplotlib\nmatplotlib.use('Agg')", "import matplotlib as mpl\nmpl.use('Agg')",
           "from rippljax.regimes import _run", "from rippljax import _x", "import rippljax._x",
           "import rippljax as rj\nrj.regimes._run(1)", "from fitting import plot\nplot._secret", "%matplotlib agg"]
    for source in bad:
        assert violations([source]), source
    good = ["import rippljax as rj\nrj.simulate(rj.figure_3('a'))", "import rippljax as rj\nrj.__version__",
            "from rippljax import afm\nafm.read_gwy", "import numpy as np\nnp._private_is_not_ours"]
    for source in good:
        assert violations([source]) == [], source


# --------------------------------------------------------------------------- comparing printed numbers
def numbers_and_skeleton(text: str):
    tokens = NUMBER.findall(text)
    skeleton = " ".join(NUMBER.sub("#", text).split())
    return tokens, skeleton


def last_digit_unit(token: str) -> float:
    mantissa, _, exponent = token.lower().partition("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    return 10.0 ** (int(exponent or 0) - decimals)


def is_integer_token(token: str) -> bool:
    return "." not in token and "e" not in token.lower()


def compare_text(committed: str, fresh: str, rtol: float = RTOL) -> list[str]:
    """Differences between two printed texts: their skeletons, integers exactly, other numbers within tolerance."""
    old_numbers, old_skeleton = numbers_and_skeleton(committed)
    new_numbers, new_skeleton = numbers_and_skeleton(fresh)
    if old_skeleton != new_skeleton or len(old_numbers) != len(new_numbers):
        return [f"text differs:\n  committed: {old_skeleton[:400]}\n  now:       {new_skeleton[:400]}"]
    problems = []
    for old, new in zip(old_numbers, new_numbers):
        if is_integer_token(old) and is_integer_token(new):
            if int(old) != int(new):
                problems.append(f"{old} -> {new} (integer)")
            continue
        a, b = float(old), float(new)
        tol = max(rtol * max(abs(a), abs(b)), last_digit_unit(old), last_digit_unit(new))
        if not abs(a - b) <= tol * (1 + 1e-9):  # the slack: 1.28 - 1.27 is a hair above 0.01 in binary
            problems.append(f"{old} -> {new} (tolerance {tol:.3g})")
    return problems


def test_comparison_rule():
    assert compare_text("lambda = 232.035 nm, slips 42", "lambda = 232.036 nm, slips 42") == []
    assert compare_text("lambda = 232.035 nm", "lambda = 232.135 nm")
    assert compare_text("slips 42", "slips 43")
    assert compare_text("A = 1.27 nm", "A = 1.28 nm") == []          # one unit of the last printed digit
    assert compare_text("A = 1.27 nm", "A = 1.30 nm")
    assert compare_text("N0 6e-13 J/s, 3(a) 1d", "N0 6.0001e-13 J/s, 3(a) 1d") == []
    assert compare_text("rippled True", "rippled False")
    assert compare_text("0.5652..1.8394", "0.5652..1.8394") == []
    assert numbers_and_skeleton("N0_J_s x64 F530nN 1d")[0] == []
    assert numbers_and_skeleton("0.5652..1.8394, 1e-3 and -2.5")[0] == ["0.5652", "1.8394", "1e-3", "-2.5"]


# --------------------------------------------------------------------------- execution
_EXECUTED: dict = {}


def executed(path: pathlib.Path):
    """The notebook as committed and as executed now from a clean kernel (once per session; cached)."""
    if path not in _EXECUTED:
        import nbformat

        committed = nbformat.read(path, as_version=4)
        fresh = nbformat.read(path, as_version=4)
        if path.name == "explore.ipynb":
            fresh.cells.append(nbformat.v4.new_code_cell(EXPLORE_CELL))
        fresh = _execute_with_a_watchdog(fresh, path)
        _EXECUTED[path] = (committed, fresh)
    return _EXECUTED[path]


#: Wall-clock seconds one notebook's execution may take before it counts as hung (the slowest takes
#: minutes on 2 cores); per cell, nbclient's own timeout.
NOTEBOOK_WALL_S = 900


def _execute_with_a_watchdog(notebook, path: pathlib.Path):
    """Execute ``notebook`` in a fresh kernel; if it has not finished within NOTEBOOK_WALL_S, once more.

    The Jupyter messaging between client and kernel can lose a reply: the kernel is idle, the
    client waits for ever (nbclient's per-cell timeout did not fire in such a hang). A hang is
    cancelled (the kernel shut down) and the notebook run again from a clean copy; a second
    hang, or any error of the notebook itself, fails the test.
    """
    import asyncio
    import copy

    import nbclient

    async def finished(client) -> bool:
        task = asyncio.ensure_future(client.async_execute())
        done, _ = await asyncio.wait({task}, timeout=NOTEBOOK_WALL_S)
        if task in done:
            task.result()  # the notebook's own error, if it raised one
            return True
        task.cancel()  # a hang: nbclient shuts the kernel down as the task unwinds
        try:
            await task
        except BaseException:  # noqa: BLE001 - whatever the cancelled run raised (e.g. "kernel died") is the hang's
            pass
        return False

    for _ in range(2):
        fresh = copy.deepcopy(notebook)
        client = nbclient.NotebookClient(fresh, timeout=600, kernel_name="python3",
                                         resources={"metadata": {"path": str(path.parent)}})
        if asyncio.run(finished(client)):
            return fresh
    raise AssertionError(f"{path.name}: execution hung twice ({NOTEBOOK_WALL_S} s each)")


def stdout_of(cell) -> str:
    return "".join(o.get("text", "") for o in cell.get("outputs", []) if o.get("output_type") == "stream"
                   and o.get("name") == "stdout")


@pytest.fixture
def clean_environment(monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")            # non-interactive backend for the kernel
    monkeypatch.delenv("JAX_ENABLE_X64", raising=False)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_notebook_runs_and_outputs_are_current(path, clean_environment):
    committed, fresh = executed(path)
    counts = [cell.execution_count for cell in committed.cells if cell.cell_type == "code"]
    assert counts == list(range(1, len(counts) + 1)), (
        f"{path.name}: commit it executed from the top in one run (execution counts {counts})")
    checks = [i for i, cell in enumerate(committed.cells) if cell.cell_type == "code" and "check" in cell.metadata.get("tags", [])]
    assert checks, f"{path.name}: no code cell is tagged 'check'"
    problems = []
    for i in checks:
        old, new = stdout_of(committed.cells[i]), stdout_of(fresh.cells[i])
        assert old.strip(), f"{path.name}: check cell {i} has no committed stdout"
        problems += [f"cell {i}: {p}" for p in compare_text(old, new)]
    assert not problems, f"{path.name} is stale against the code (re-execute and commit it):\n" + "\n".join(problems)


def cli_record(setting: dict, length_um: float) -> dict:
    flags = {"N_nm_s": "--N", "N0_J_s": "--N0", "k_N_m": "--k", "v_um_s": "--v", "sigma_nm": "--sigma"}
    defaults = {"N_nm_s": 100.0, "N0_J_s": 0.6e-12, "k_N_m": 2.0, "v_um_s": 10.0, "sigma_nm": 50.0}
    args = [sys.executable, "-m", "rippljax", "simulate", "--length", repr(float(length_um)), "--json",
            "--pileup", setting.get("pileup", "1d")]
    for name, flag in flags.items():
        args += [flag, repr(float(setting.get(name, defaults[name])))]
    done = subprocess.run(args, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def close(a, b, atol=0.0) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return math.isclose(a, b, rel_tol=RTOL, abs_tol=atol)


def explore_report() -> dict:
    """The JSON the explorer's last cell prints after ``EXPLORE_CHECK `` (its callbacks' results), fresh run."""
    _, fresh = executed(ROOT / "notebooks" / "explore.ipynb")
    text = stdout_of(fresh.cells[-1])
    line = next(line for line in text.splitlines() if line.startswith("EXPLORE_CHECK "))
    return json.loads(line[len("EXPLORE_CHECK "):])


@pytest.mark.skipif(not (ROOT / "notebooks" / "explore.ipynb").exists(), reason="no explorer notebook")
def test_explore_callback_matches_the_command_line(clean_environment):
    report = explore_report()
    assert len(report["results"]) == len(EXPLORE_SETTINGS)
    problems = []
    for entry in report["results"]:
        setting, ours = entry["setting"], entry["result"]
        assert ours["complete"], setting
        cli = cli_record(setting, report["length_um"])
        if not close(ours["wavelength_nm"], cli["wavelength_nm"]):
            problems.append(f"{setting}: lambda {ours['wavelength_nm']} (explore) vs {cli['wavelength_nm']} (simulate --json)")
        if not close(ours["amplitude_nm"], cli["amplitude_nm"], atol=A_ATOL_NM):
            problems.append(f"{setting}: A {ours['amplitude_nm']} (explore) vs {cli['amplitude_nm']} (simulate --json)")
        if not close(ours["Gamma"], cli["Gamma"]):
            problems.append(f"{setting}: Gamma {ours['Gamma']} vs {cli['Gamma']}")
    assert not problems, "\n".join(problems)


def cli_raster_record(setting: dict, length_um: float) -> dict:
    flags = {"N_nm_s": "--N", "N0_J_s": "--N0", "k_N_m": "--k", "v_um_s": "--v", "sigma_nm": "--sigma"}
    defaults = {"N_nm_s": 100.0, "N0_J_s": 0.6e-12, "k_N_m": 2.0, "v_um_s": 10.0, "sigma_nm": 50.0}
    args = [sys.executable, "-m", "rippljax", "raster", "--length", repr(float(length_um)), "--json", "--quiet",
            "--pileup", setting.get("pileup", "1d"), "--lines", str(setting.get("n_lines", 24)),
            "--spacing-nm", repr(float(setting.get("spacing_nm", 40.0))), "--pattern", setting.get("pattern", "raster")]
    if setting.get("retrace", False):
        args.append("--retrace")
    for name, flag in flags.items():
        args += [flag, repr(float(setting.get(name, defaults[name])))]
    done = subprocess.run(args, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.mark.skipif(not (ROOT / "notebooks" / "explore.ipynb").exists(), reason="no explorer notebook")
def test_explore_raster_callback_matches_the_command_line(clean_environment):
    report = explore_report()
    assert len(report["raster"]) == len(EXPLORE_RASTER_SETTINGS)
    problems = []
    for entry in report["raster"]:
        setting, ours = entry["setting"], entry["result"]
        assert ours["complete"], setting
        assert ours["n_lines"] == setting.get("n_lines", 24) and len(ours["slips"]) == ours["n_lines"], setting
        cli = cli_raster_record(setting, report["length_um"])
        image = cli["image_observables"]
        assert cli["complete"], setting
        if not close(ours["wavelength_nm"], image["wavelength_nm"]):
            problems.append(f"{setting}: lambda {ours['wavelength_nm']} (explore_raster) vs {image['wavelength_nm']} "
                            "(raster --json)")
        if not close(ours["amplitude_nm"], image["amplitude_nm"]):
            problems.append(f"{setting}: A {ours['amplitude_nm']} (explore_raster) vs {image['amplitude_nm']} (raster --json)")
        if not close(ours["Gamma"], cli["inputs"]["Gamma"]):
            problems.append(f"{setting}: Gamma {ours['Gamma']} vs {cli['inputs']['Gamma']}")
    assert not problems, "\n".join(problems)
