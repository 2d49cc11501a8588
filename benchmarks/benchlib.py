"""What every benchmark shares: machine info, warm timing, markdown tables, and the results files.

Each benchmark writes ``benchmarks/results/<name>.json`` (the raw numbers, the
machine, the tables) and ``benchmarks/results/<name>.md`` (the same tables, each
in a marked block)::

    <!-- table: line -->
    *caption: what was measured, where, when*

    | ... | ... |
    <!-- /table -->

``benchmarks/readme_tables.py`` copies those blocks into the blocks of the same
name in README.md and docs/, so every number in those tables comes from one results file.
This module imports neither JAX nor rippljax at import time (bench_line spawns
its memory probes before JAX starts).
"""

from __future__ import annotations

import datetime
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"

BLOCK_OPEN = "<!-- table: {} -->"
BLOCK_CLOSE = "<!-- /table -->"


# ---------------------------------------------------------------------------
# timing
# ---------------------------------------------------------------------------
def timed(fn, repeats):
    """Run ``fn`` ``repeats`` times; its last output and the wall times (s)."""
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return out, times


def first_and_warm(fn, repeats):
    """The first call's time (compile included) and the median of ``repeats`` warm calls after it."""
    t = time.perf_counter()
    fn()
    first = time.perf_counter() - t
    _, warm = timed(fn, repeats)
    return first, statistics.median(warm), warm


def finite(x):
    """``float(x)``, or None when it is not finite (JSON has no NaN)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


# ---------------------------------------------------------------------------
# machine
# ---------------------------------------------------------------------------
def git(*args, cwd=ROOT):
    try:
        return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=30).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def tree_label(cwd=ROOT):
    """The commit a tree is at (short), with ``+changes`` when the working tree differs from it."""
    commit = git("rev-parse", "--short", "HEAD", cwd=cwd) or "unknown"
    dirty = git("status", "--porcelain", "--untracked-files=no", "--", "rippljax", "fitting", cwd=cwd)
    return f"{commit}+changes" if dirty else commit


def machine_info():
    """CPU model and cores, memory, platform, versions, JAX backend and precision, date, commit."""
    info = {
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "cpu_model": None,
        "cpu_count": os.cpu_count(),
        "cpu_affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "git_commit": git("rev-parse", "HEAD") or None,
        "tree": tree_label(),
    }
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu_model"] = line.split(":", 1)[1].strip()
                break
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                info["mem_total_kib"] = int(line.split()[1])
                break
    except OSError:
        pass
    if info["cpu_model"] is None:
        info["cpu_model"] = platform.processor() or platform.machine()
    if "jax" in sys.modules:
        import jax
        import numpy as np

        info.update(numpy=np.__version__, jax=jax.__version__, jax_backend=jax.default_backend(),
                    jax_devices=len(jax.devices()), jax_enable_x64=bool(jax.config.jax_enable_x64),
                    xla_flags=os.environ.get("XLA_FLAGS", ""))
        for name in ("jaxlib", "equinox"):
            try:
                info[name] = __import__(name).__version__
            except Exception:  # noqa: BLE001 - versions are informative only
                pass
    return info


def machine_line(m):
    """One line for a table's caption: CPU, cores, JAX, precision, date, commit."""
    cores = m.get("cpu_affinity") or m.get("cpu_count")
    jax_part = f"JAX {m['jax']} ({m.get('jax_backend', '?')}, {'float64' if m.get('jax_enable_x64') else 'float32'})" \
        if "jax" in m else "JAX not loaded"
    load = m.get("load_average_1min")
    load_part = "" if load is None else f" (load {load:.1f} at the start)"
    return f"{m.get('cpu_model')}, {cores} cores{load_part}; {jax_part}; {m['date']}; code {m['tree']}"


def caption(script, m, quick, what):
    """The caption every results table carries: what, how to rerun, on what machine, and whether it was quick."""
    text = f"*{what} `python benchmarks/{script}` on {machine_line(m)}.*"
    if quick:
        text += (f" *Quick run (`--quick`: fewer points and repeats, a smoke check of the script, "
                 f"not the benchmark's numbers).*")
    return text


# ---------------------------------------------------------------------------
# tables and results files
# ---------------------------------------------------------------------------
def markdown_table(header, rows):
    lines = ["| " + " | ".join(str(h) for h in header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join("" if c is None else str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def block(table_id, content):
    return f"{BLOCK_OPEN.format(table_id)}\n{content.strip()}\n{BLOCK_CLOSE}"


def write_results(name, *, title, tables, data, machine, quick, out_dir=None, notes=()):
    """Write ``<out_dir>/<name>.json`` and ``<name>.md``; return the two paths.

    tables: ``{table_id: markdown}`` (caption and table; the block's whole
    content). data: the raw numbers (JSON-serialisable; NaN becomes null).
    notes: paragraphs printed under the blocks in the .md only.
    """
    out_dir = RESULTS if out_dir is None else Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    record = {"benchmark": name, "quick": bool(quick), "machine": machine, "tables": dict(tables), "data": data}
    json_path, md_path = out_dir / f"{name}.json", out_dir / f"{name}.md"
    json_path.write_text(json.dumps(_clean(record), indent=1, ensure_ascii=False) + "\n")
    parts = [f"# {title}", "", f"Written by `benchmarks/{name_to_script(name)}`; "
             "`python benchmarks/readme_tables.py` copies the blocks below into README.md and docs/.", ""]
    for table_id, content in tables.items():
        parts += [block(table_id, content), ""]
    for note in notes:
        parts += [note, ""]
    md_path.write_text("\n".join(parts).rstrip() + "\n")
    print(f"Wrote {json_path.relative_to(ROOT) if json_path.is_relative_to(ROOT) else json_path} and "
          f"{md_path.name}", file=sys.stderr)
    return json_path, md_path


SCRIPTS = {"line": "bench_line.py", "sweep": "bench_sweep.py", "accuracy": "bench_accuracy.py",
           "fit": "bench_fit.py", "afm_accuracy": "afm_accuracy.py", "gradients": "bench_gradients.py",
           "regimes": "bench_regimes.py", "raster": "bench_raster.py"}


def name_to_script(name):
    return SCRIPTS.get(name, f"{name}.py")


def _clean(x):
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if hasattr(x, "item") and callable(x.item):  # NumPy scalars
        return _clean(x.item())
    return x
