"""rippljax: a differentiable JAX simulator of AFM-tip-induced nano-ripples (Gnecco et al. 2015)."""

from .model.kernel import alpha_1d, alpha_3d, kernel, kernel_curvature_at_centre
from .line_observables import Observables, observables
from .model.steady import steady_taper
from .model.scene import Outputs, Scene, figure_3, make_scene, validate_scene
from .simulation import Simulation, layout_for, simulate
from .solvers import SOLVERS, AbstractTipSolver, DynamicTip, Layout, QuasistaticTracker, SmoothTracker
from .master import MasterCurves, master_curves
from .sweeps import SweepResult, sweep
from .regimes import CriticalValue, RegimeBounds, classify, critical_gamma, critical_value, criterion_gamma, regime_bounds
from .sensitivity import Elasticities, elasticities
from .image_observables import ImageObservables, observe_image
from .scans import Passes, RasterBatch, RasterImage, Strokes, passes, raster, raster_batch, raster_ensemble

__all__ = [
    "AbstractTipSolver",
    "DynamicTip",
    "CriticalValue",
    "Elasticities",
    "ImageObservables",
    "Passes",
    "RasterBatch",
    "RasterImage",
    "Strokes",
    "observe_image",
    "passes",
    "raster",
    "raster_batch",
    "raster_ensemble",
    "RegimeBounds",
    "SweepResult",
    "classify",
    "critical_gamma",
    "critical_value",
    "criterion_gamma",
    "elasticities",
    "regime_bounds",
    "sweep",
    "MasterCurves",
    "master_curves",
    "Layout",
    "Observables",
    "Outputs",
    "QuasistaticTracker",
    "SOLVERS",
    "Scene",
    "Simulation",
    "SmoothTracker",
    "alpha_1d",
    "alpha_3d",
    "figure_3",
    "kernel",
    "kernel_curvature_at_centre",
    "layout_for",
    "make_scene",
    "observables",
    "simulate",
    "validate_scene",
    "steady_taper",
]
__version__ = "0.1.0"
