"""Every public function checks its arguments at the door: the table of what each accepts, and bad values drawn for it.

:data:`rippljax.arguments.ACCEPTS` is the table (one row per public function,
one spec per parameter); the checks the functions run are the table's. Here,
for every parameter of every row, hypothesis draws values the parameter's spec
refuses (wrong types, out of range, NaN, inf, the open ends of a range, ...),
calls the function with valid values for the other parameters, and expects a
``ValueError`` whose message starts with the parameter's name, before anything
is computed. A new public function is covered by declaring its row.
"""

from __future__ import annotations

import importlib
import inspect
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fitting
import fitting.measurements
import rippljax as rj
import rippljax.afm  # noqa: F401 - imported so that its rows are declared
import rippljax.distributed  # noqa: F401
from rippljax import arguments as arg
from fitting.models import model_for
from fitting.problem import make_problem
from fitting.profile import ProfileData
from rippljax.afm import Topography

#: The callables of the public namespaces that are classes or tables, not functions (with why they need no row):
NOT_FUNCTIONS = {
    # result and option types: built by the library, or frozen dataclasses of flags
    "CriticalValue", "Elasticities", "ImageObservables", "MasterCurves", "Observables", "Outputs", "Passes",
    "RasterBatch", "RasterImage", "RegimeBounds", "Scene", "Simulation", "Strokes", "SweepResult", "Layout",
    # solvers: their resolution is checked against the scene by ``solver.validate(scene)`` at every door
    "AbstractTipSolver", "DynamicTip", "QuasistaticTracker", "SmoothTracker",
}
#: The same for the fitting layer's namespace: the result and data types and its error (built by its readers
#: and fits, or raised by them)
FITTING_NOT_FUNCTIONS = {"FitResult", "LoadSeries", "MeasurementError", "OneLoad", "ProfileData", "Series"}
#: The functions of the other namespaces users call whose rows are required too (module -> names): the AFM
#: readers and the measurement of an image, the series readers. A namespace's new door is one entry here.
DOORS = {
    "rippljax.afm": ("read_topography", "read_gwy", "read_npy", "read_text", "measure_image"),
    "rippljax.distributed": ("start",),
    "fitting.measurements": ("read_series", "parse_series", "series_from_arrays", "write_series"),
    "fitting": ("fit", "fit_viscoplastic", "fit_profile_data", "simulate_series", "simulator_check", "model_for",
                "plot_fit", "solve", "solve_host", "optimistix_lm", "adam", "lbfgs", "central_difference"),
}


def test_every_public_function_has_a_row():
    missing = []
    for name in rj.__all__:
        value = getattr(rj, name)
        if callable(value) and name not in NOT_FUNCTIONS and f"rippljax.{name}" not in arg.ACCEPTS:
            missing.append(f"rippljax.{name}")
    missing += [f"{module}.{n}" for module, names in DOORS.items() for n in names
                if f"{module}.{n}" not in arg.ACCEPTS]
    assert not missing, missing
    assert set(NOT_FUNCTIONS) <= set(rj.__all__)  # the exemptions name what exists


def test_every_public_function_of_the_fitting_layer_has_a_row():
    """Every callable of ``fitting.__all__`` is a class exempted above or a function with a row (the readers
    keep theirs under ``fitting.measurements``)."""
    missing = [name for name in fitting.__all__ if callable(getattr(fitting, name)) and
               name not in FITTING_NOT_FUNCTIONS and getattr(getattr(fitting, name), "accepts", None) not in arg.ACCEPTS]
    assert not missing, missing
    assert FITTING_NOT_FUNCTIONS <= set(fitting.__all__)
    assert {"COLUMNS", "METHODS", "REQUIRED"} <= set(fitting.__all__)  # tables, not callables: no row
    assert not any(callable(getattr(fitting, n)) for n in ("COLUMNS", "METHODS", "REQUIRED"))


# ----------------------------------------------------------------------------- valid values of each spec

SCENE = rj.figure_3("a", length_um=1.0)
BOUNDS = rj.RegimeBounds(0.5, 0.555, 1.2, 2.0, 0.01, 0.711, 9.7)
SERIES = fitting.measurements.series_from_arrays(F_N_nN=[10.0], v_um_s=[1.0], wavelength_nm=[100.0],
                                                 wavelength_err_nm=[1.0])
PROFILE = ProfileData(stats=np.full((2, 4), 0.5), noise_nm=0.1, line_length_nm=2000.0, pixel_nm=10.0, trim=0.1,
                      degree=1, wavelength_nm=200.0, amplitude_nm=2.0, wavelength_err_nm=5.0,
                      single_line_lambda_err_nm=10.0, median_line=np.zeros(200), window_nm=(400.0, 1600.0),
                      levels_nm=np.array([-1.0, 0.0, 1.0]))
#: a result as a fit reports it (what simulator_check and plot_fit read: never reached, a bad value comes first)
RESULT = fitting.FitResult(names=("N_nm_s",), values={"N_nm_s": 1.0}, errors={"N_nm_s": 0.1}, fixed={},
                           identifiable={"N_nm_s": True}, derived={}, chi2=1.0, dof=1, free=("N_nm_s",),
                           optimiser={}, raw_values={"N_nm_s": 1.0}, head={})
#: a traceable residual problem of the master-curve fit (for the driver's methods)
PROBLEM = make_problem(SERIES, model_for(SERIES), rj.master_curves("1d"), {}, model_for(SERIES).bounds(SERIES))
#: an instance of each class a spec may name (Simulation's row has no other parameter to fill)
INSTANCES = {
    "rippljax.model.scene:Scene": SCENE,
    "rippljax.regimes:RegimeBounds": BOUNDS,
    "rippljax.afm._topography:Topography": Topography(np.zeros((2, 40)), 10.0),
    "fitting.measurements:Series": SERIES,
    "fitting.profile:ProfileData": PROFILE,
    "fitting.result:FitResult": RESULT,
    "fitting.problem:Problem": PROBLEM,
    "collections.abc:Mapping": {"k_N_m": [2.0]},
    "builtins:tuple": (0.2, 1.6),
    "builtins:str": "a",
    "builtins:dict": {},
}


def valid(spec, default):
    """A value ``spec`` accepts: the function's default where it has one, else one made from the spec."""
    if default is not inspect.Parameter.empty:
        return default
    if isinstance(spec, arg.Whole):
        return spec.minimum
    if isinstance(spec, arg.Number):
        lo = spec.lo if math.isfinite(spec.lo) else -1.0
        hi = spec.hi if math.isfinite(spec.hi) else lo + 2.0
        return 0.5 * (lo + hi) if math.isfinite(spec.hi) else (max(lo, 0.0) + 1.0)
    if isinstance(spec, arg.Image):
        return np.zeros((4, 40))
    if isinstance(spec, arg.Choice):
        return spec.options[0]
    if isinstance(spec, arg.Path):
        return "/no-such-folder-of-rippljax/not-read.csv"  # never written: the bad value is refused first
    if isinstance(spec, arg.Text):
        return "nm"
    if isinstance(spec, arg.Instance):
        return INSTANCES[spec.types[0]]
    if isinstance(spec, arg.Callback) and not spec.optional:
        return lambda *values: values  # never called: the bad value is refused first
    if spec.optional:
        return None
    raise AssertionError(f"no valid value for {spec}")


# ----------------------------------------------------------------------------- bad values of each spec

NOT_A_NUMBER = st.sampled_from(["1.5", "abc", b"1", [], {}, object(), True, False, np.bool_(True)])


def bad(spec) -> st.SearchStrategy:
    """Values ``spec`` refuses."""
    none = [st.none()] if not spec.optional else []
    if isinstance(spec, arg.Flag):
        return st.one_of(st.sampled_from(["no", "", "False", 0, 1, 1.0, [True], np.int64(1)]), *none)
    if isinstance(spec, arg.Whole):
        outside = [st.integers(max_value=spec.minimum - 1)]
        if spec.maximum is not None:
            outside.append(st.integers(min_value=spec.maximum + 1))
        kinds = st.sampled_from([True, False, 2.0, 2.5, "3", np.float64(3.0), float("nan")])
        return st.one_of(*outside, kinds, *none)
    if isinstance(spec, arg.Number):
        outside = [st.just(math.inf), st.just(-math.inf)] + ([] if spec.nan_ok else [st.just(math.nan)])
        if math.isfinite(spec.lo):
            outside.append(st.floats(max_value=spec.lo, exclude_max=not spec.lo_open, allow_nan=False,
                                     allow_infinity=False))
        if math.isfinite(spec.hi):
            outside.append(st.floats(min_value=spec.hi, exclude_min=not spec.hi_open, allow_nan=False,
                                     allow_infinity=False))
        drawn = st.one_of(*outside)
        if spec.array:  # one bad element among good ones
            good = valid(spec, inspect.Parameter.empty)
            drawn = st.one_of(drawn, drawn.map(lambda v: np.array([good, v, good])))
        else:
            drawn = st.one_of(drawn, st.just(np.array([1.0, 2.0])))
        not_numbers = NOT_A_NUMBER.filter(lambda v: not (spec.empty_ok and isinstance(v, list) and not v))
        words = [st.sampled_from([w for c in spec.choices for w in (c.upper(), c + " ", c[:-1])])] if spec.choices else []
        return st.one_of(drawn, not_numbers, *words, *none)  # an empty list is an empty array where accepted
    if isinstance(spec, arg.Choice):
        return st.one_of(st.text(max_size=8).filter(lambda t: t not in spec.options),
                         st.sampled_from([1, 2.0, [spec.options[0]]] +
                                         [o.upper() for o in spec.options if o.upper() not in spec.options]),
                         *none)
    if isinstance(spec, arg.Image):
        with_nan = np.zeros((3, 40))
        with_nan[1, 7] = np.nan
        return st.one_of(st.sampled_from([np.zeros(40), np.zeros((2, 3, 40)), np.zeros((0, 0)), np.zeros((3, 0)),
                                          np.zeros((3, 1)), with_nan, np.full((2, 40), np.inf), "abc", 1.0,
                                          [["a", "b"]]]), *none)
    if isinstance(spec, (arg.Instance, arg.Pair)):
        classes = tuple(arg._resolve(t) for t in spec.types)
        return st.one_of(st.sampled_from([1, 2.5, "text", object(), b"x", (1, 2, 3)]).filter(
            lambda v: not isinstance(v, classes) and not (isinstance(spec, arg.Pair) and
                                                          isinstance(v, tuple) and len(v) == 2)), *none)
    if isinstance(spec, arg.Path):
        return st.one_of(st.sampled_from(["", "   ", 3, 2.5, b"file.csv", ["a.csv"]]), *none)
    if isinstance(spec, arg.Text):
        return st.one_of(st.sampled_from([3, 2.5, b"nm", ["nm"], object()]), *none)
    if isinstance(spec, arg.Callback):
        kinds = ["yes", 3, 2.5, [print]] + ([] if spec.flag else [True, False])
        return st.one_of(st.sampled_from(kinds), *none)
    raise AssertionError(f"no strategy of bad values for {type(spec).__name__}: add one here")


def _function(key):
    """The function a row declares, as users call it ('rippljax.raster', 'fitting.measurements.read_series')."""
    module, _, name = key.rpartition(".")
    return getattr(importlib.import_module(module), name)


CASES = [(key, name) for key, row in sorted(arg.ACCEPTS.items()) for name in row]


@pytest.mark.parametrize("key, name", CASES, ids=[f"{k}:{n}" for k, n in CASES])
def test_bad_values_are_refused_naming_the_parameter(key, name):
    function = _function(key)
    row = arg.ACCEPTS[key]
    signature = inspect.signature(function)
    good = {p: valid(row[p], signature.parameters[p].default) for p in row if p != name}
    positional = [p for p, q in signature.parameters.items() if q.kind is q.POSITIONAL_OR_KEYWORD]

    @settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
    @given(value=bad(row[name]))
    def refused(value):
        values = dict(good, **{name: value})
        args = [values.pop(p) for p in positional if p in values]
        with pytest.raises(ValueError) as caught:
            function(*args, **values)
        # a type refused at the door names the parameter; a value a function checks itself may be named
        # as one of its arguments says (``layout_for``'s ``where``)
        reported = getattr(row[name], "reported_as", None)
        names = (name,) if reported is None else (name, dict(good, **{name: value})[reported])
        assert str(caught.value).startswith(tuple(f"{n}: " for n in names)), (key, name, value, str(caught.value))

    refused()


@pytest.mark.parametrize("key", sorted(arg.ACCEPTS))
def test_every_parameter_is_declared(key):
    """The row names exactly the function's parameters (``accepts`` refuses a row that does not)."""
    signature = inspect.signature(_function(key))
    declared = {p for p, q in signature.parameters.items() if q.kind is not q.VAR_KEYWORD}
    assert set(arg.ACCEPTS[key]) == declared


def test_traced_values_are_left_to_the_function():
    """Under jit and grad a scene's numbers are tracers: the door checks none of them, so the program traces."""
    import jax
    import jax.numpy as jnp

    spec = arg.Number(0.0, 1.0)
    jax.jit(lambda x: spec.check("x", x) or x)(jnp.asarray(5.0))  # 5 is out of range, but traced
    with pytest.raises(ValueError, match="^x: "):
        spec.check("x", jnp.asarray(5.0))  # concrete: checked
    gradient = jax.grad(lambda s: rj.steady_taper(jnp.asarray([0.5]), s)[0])(1.0)
    assert np.isfinite(float(gradient))


def test_the_fitting_doors_accept_what_their_specs_allow():
    """The words a number may be (τ "free") pass, a near miss does not; a host problem with every parameter
    held has an empty point, and its central difference is the empty Jacobian (one of x³ is 3x² + h²)."""
    tau = arg.ACCEPTS["fitting.fit_viscoplastic"]["tau"]
    tau.check("tau", "free")
    tau.check("tau", 1e-6)
    for word in ("Free", "free ", "fre", "1"):
        with pytest.raises(ValueError, match="^tau: expected a finite number in \\[1e-06, 1e\\+06\\] s or 'free'"):
            tau.check("tau", word)

    def batch(X):
        return np.asarray(X) ** 3, [None] * len(X)

    f, _, jacobian = fitting.central_difference(batch, np.zeros(0), 1e-3)
    assert f.shape == (0,) and jacobian.shape == (0, 0)
    f, _, jacobian = fitting.central_difference(batch, [1.0, 2.0], 1e-3)
    np.testing.assert_allclose(jacobian, np.diag([3.0 + 1e-6, 12.0 + 1e-6]), rtol=1e-9)
