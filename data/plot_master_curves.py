"""Draw docs/master_curves.png from the packaged master-curve tables (run after make_master_curves.py)."""

import pathlib

import rippljax as rj
from rippljax.master import read_table, table_path
from rippljax.plotting import plot_master_curves

if __name__ == "__main__":
    out = pathlib.Path(__file__).resolve().parent.parent / "docs" / "master_curves.png"
    tables = {p: (read_table(table_path(p))[0], rj.master_curves(p)) for p in ("1d", "3d")}
    plot_master_curves(tables, out)
    print(f"wrote {out}")
