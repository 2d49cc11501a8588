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


def read_run(out: pathlib.Path) -> dict:
    """A ``bench_fit.py`` run's fit.json: (series, method) -> (first_s, warm_median_s, chi2)."""
    data = json.loads((out / "fit.json").read_text())["data"]
    return {f"{f['series']}|{f['method']}": (f["first_s"], f["warm_median_s"], f["chi2"]) for f in data["fits"]}


def run_once(checkout: pathlib.Path) -> dict:
    """One ``bench_fit.py`` run in ``checkout`` (its fit.json in a fresh directory, named on stderr)."""
    out = pathlib.Path(tempfile.mkdtemp())
    env = dict(os.environ, PYTHONPATH=str(checkout))
    subprocess.run([sys.executable, str(checkout / "benchmarks" / "bench_fit.py"), "--output-dir", str(out)],
                   cwd=checkout, env=env, check=True, stdout=subprocess.DEVNULL)
    return read_run(out)


def collected(log: pathlib.Path) -> dict:
    """The runs a log of this script names ("Wrote DIR/fit.json", then "round i: NAME done"), by name."""
    runs, last = {"baseline": [], "this": []}, None
    for line in log.read_text().splitlines():
        if line.startswith("Wrote ") and "fit.json" in line:
            last = pathlib.Path(line.split()[1]).parent
        elif line.startswith("round ") and line.endswith(" done") and last is not None:
            runs[line.split()[2]].append(read_run(last))
            last = None
    n = min(len(runs["baseline"]), len(runs["this"]))
    return {k: v[:n] for k, v in runs.items()}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("baseline", type=pathlib.Path, help="a checkout of the baseline commit")
    parser.add_argument("--this", type=pathlib.Path, default=ROOT,
                        help="the checkout measured against the baseline [this one]")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--label-baseline", default="baseline")
    parser.add_argument("--output-dir", type=pathlib.Path, default=benchlib.RESULTS)
    parser.add_argument("--collect", type=pathlib.Path, metavar="LOG",
                        help="tabulate the completed rounds named in LOG (this script's output) instead of running")
    args = parser.parse_args(argv)
    machine = benchlib.machine_info()
    runs = collected(args.collect) if args.collect else {"baseline": [], "this": []}
    if args.collect:
        args.rounds = len(runs["this"])
    for i in range(0 if args.collect else args.rounds):
        order = (("baseline", args.baseline), ("this", args.this))
        for name, checkout in (order if i % 2 == 0 else order[::-1]):
            runs[name].append(run_once(checkout.resolve()))
            print(f"round {i + 1}: {name} done", flush=True)
    keys = list(runs["baseline"][0])
    rows, data = [], []
    for key in keys:
        series, method = key.split("|")
        med = {n: [statistics.median(r[key][j] for r in runs[n]) for j in (0, 1)] for n in runs}
        # the warm time over the same run's optimistix fit of the same series (the same code in both
        # checkouts): a ratio the machine's load, which drifts between runs, cancels from
        ref = f"{series}|optimistix"
        rel = {n: statistics.median(r[key][1] / r[ref][1] for r in runs[n]) for n in runs}
        chi2 = {n: runs[n][0][key][2] for n in runs}
        data.append({"series": series, "method": method, "first_s": {n: med[n][0] for n in runs},
                     "warm_s": {n: med[n][1] for n in runs}, "warm_over_optimistix": rel, "chi2": chi2})
        rows.append((series, method, f"{med['baseline'][0]:.2f}", f"{med['this'][0]:.2f}",
                     f"{med['this'][0] / med['baseline'][0]:.2f}", f"{med['baseline'][1]:.3f}", f"{med['this'][1]:.3f}",
                     f"{med['this'][1] / med['baseline'][1]:.2f}", f"{rel['baseline']:.2f} / {rel['this']:.2f}",
                     f"{chi2['baseline']:.4f} / {chi2['this']:.4f}"))
    header = ("series", "method", f"first fit (s), {args.label_baseline}", "first fit (s), this",
              "ratio", f"warm fit (s), {args.label_baseline}", "warm fit (s), this", "ratio",
              "warm / the same run's optimistix warm, baseline / this", "χ² baseline / this")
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
