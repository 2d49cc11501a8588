"""Master curves λ/σ = f(Γ), A·v/(Nσ) = g(Γ), h_max·v/(Nσ), F_L,max/(kσ): tabulated by the simulator, splined."""

from .curves import COLUMNS, CURVES, MasterCurves, Prediction, from_table, master_curves, pileup_alpha, read_table, table_path
from .tabulate import MASTER_TRACKER, tabulate

__all__ = [
    "COLUMNS",
    "CURVES",
    "MASTER_TRACKER",
    "MasterCurves",
    "Prediction",
    "from_table",
    "master_curves",
    "pileup_alpha",
    "read_table",
    "table_path",
    "tabulate",
]
