"""Benchmark: ``bench_fit.py`` in a baseline checkout and in this one, alternating, medians side by side.

    python benchmarks/bench_fit_side_by_side.py BASELINE_DIR [--rounds 3] [--label-baseline 854b286]

Each round runs ``benchmarks/bench_fit.py`` once in the baseline checkout and once in this one
(the order alternating from round to round, each in a fresh process with ``PYTHONPATH`` set to
its checkout), so a load that changes during the run falls on both. Reports, per series and
optimiser, the median over rounds of the first fit (compilation included) and of the warm fit
(itself a median of three calls), and their ratio (this / baseline). Writes
benchmarks/results/fit_side_by_side.json and .md.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile

import benchlib

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent


def run_once(checkout: pathlib.Path) -> dict:
    """One ``bench_fit.py`` run in ``checkout``: (series, method) -> (first_s, warm_median_s, chi2)."""
    out = pathlib.Path(tempfile.mkdtemp())
    env = dict(os.environ, PYTHONPATH=str(checkout))
    subprocess.run([sys.executable, str(checkout / "benchmarks" / "bench_fit.py"), "--output-dir", str(out)],
                   cwd=checkout, env=env, check=True, stdout=subprocess.DEVNULL)
    data = json.loads((out / "fit.json").read_text())["data"]
    return {f"{f['series']}|{f['method']}": (f["first_s"], f["warm_median_s"], f["chi2"]) for f in data["fits"]}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("baseline", type=pathlib.Path, help="a checkout of the baseline commit")
    parser.add_argument("--this", type=pathlib.Path, default=ROOT,
                        help="the checkout measured against the baseline [this one]")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--label-baseline", default="baseline")
    parser.add_argument("--output-dir", type=pathlib.Path, default=benchlib.RESULTS)
    args = parser.parse_args(argv)
    machine = benchlib.machine_info()
    runs = {"baseline": [], "this": []}
    for i in range(args.rounds):
        order = (("baseline", args.baseline), ("this", args.this))
        for name, checkout in (order if i % 2 == 0 else order[::-1]):
            runs[name].append(run_once(checkout.resolve()))
            print(f"round {i + 1}: {name} done", flush=True)
    keys = list(runs["baseline"][0])
    rows, data = [], []
    for key in keys:
        series, method = key.split("|")
        med = {n: [statistics.median(r[key][j] for r in runs[n]) for j in (0, 1)] for n in runs}
        chi2 = {n: runs[n][0][key][2] for n in runs}
        data.append({"series": series, "method": method, "first_s": {n: med[n][0] for n in runs},
                     "warm_s": {n: med[n][1] for n in runs}, "chi2": chi2})
        rows.append((series, method, f"{med['baseline'][0]:.2f}", f"{med['this'][0]:.2f}",
                     f"{med['this'][0] / med['baseline'][0]:.2f}", f"{med['baseline'][1]:.3f}", f"{med['this'][1]:.3f}",
                     f"{med['this'][1] / med['baseline'][1]:.2f}", f"{chi2['baseline']:.4f} / {chi2['this']:.4f}"))
    header = ("series", "method", f"first fit (s), {args.label_baseline}", "first fit (s), this",
              "ratio", f"warm fit (s), {args.label_baseline}", "warm fit (s), this", "ratio", "χ² baseline / this")
    what = (f"`benchmarks/bench_fit.py` in a checkout of {args.label_baseline} and in this one, alternating, "
            f"{args.rounds} rounds, medians (the warm fit is itself the median of 3 calls). Measured by")
    tables = {"fit_side_by_side": benchlib.caption("bench_fit_side_by_side.py", machine, False, what) + "\n\n"
              + benchlib.markdown_table(header, rows)}
    print(tables["fit_side_by_side"])
    benchlib.write_results("fit_side_by_side", title="Fitting before and after, side by side "
                           "(benchmarks/bench_fit_side_by_side.py)", tables=tables,
                           data={"fits": data, "rounds": args.rounds, "baseline": args.label_baseline},
                           machine=machine, quick=False, out_dir=args.output_dir)


if __name__ == "__main__":
    main()
