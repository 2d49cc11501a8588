"""What each public function accepts: one table, and the check at its door.

Every public function of ``rippljax`` and of the fitting layer is declared with
:func:`accepts`, one :class:`Spec` per parameter: the declaration is a row of
:data:`ACCEPTS`, and the wrapped function checks each argument against its
spec before it does anything else, raising a ``ValueError`` that starts with
the parameter's name (``"n_lines: ..."``; the command line spells it as its
flag). The same table drives the property test that draws bad values for every
parameter of every row, so a new function is covered by declaring it.

Specs check what is concrete and leave what ``jit``, ``vmap`` or ``grad``
traces: a traced number cannot be compared by a Python ``if``, and the static
arguments (whole numbers, flags, choices) are never traced.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
import os

import jax
import numpy as np

#: function (module.name as users call it) -> {parameter: Spec}
ACCEPTS: dict[str, dict[str, "Spec"]] = {}


def concrete_array(value):
    """``value`` as a float64 array (as given: float32 would turn 1e-300 into 0), or None when it is traced;
    TypeError or ValueError when it is not numbers."""
    try:
        return np.asarray(value, dtype=np.float64)
    except (jax.errors.ConcretizationTypeError, jax.errors.TracerArrayConversionError):
        return None


def _traced(value) -> bool:
    return isinstance(value, jax.core.Tracer)


def _shown(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:60] + "..."


def _concrete_or_refused(name, value, expected: str):
    """``value`` as a float64 array, None when it is traced, or ValueError naming ``name`` when it is not numbers."""
    if _traced(value):
        return None
    try:
        return concrete_array(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected {expected}, got {_shown(value)}") from None


class Spec:
    """What one parameter accepts; ``check(name, value)`` raises ValueError naming it."""

    optional = False

    def check(self, name: str, value) -> None:
        if value is None:
            if not self.optional:
                raise ValueError(f"{name}: a value is required, got None")
            return
        self.check_value(name, value)

    def check_value(self, name, value) -> None:  # pragma: no cover - every spec defines it
        raise NotImplementedError


@dataclasses.dataclass(frozen=True)
class Flag(Spec):
    """A bool (Python's or NumPy's), never a string or a number that happens to be truthy."""

    optional: bool = False

    def check_value(self, name, value):
        if not isinstance(value, (bool, np.bool_)):
            raise ValueError(f"{name}: expected True or False, got {_shown(value)}")


@dataclasses.dataclass(frozen=True)
class Whole(Spec):
    """A whole number (int or NumPy integer, not a bool) in [minimum, maximum]."""

    minimum: int
    maximum: int | None = None
    optional: bool = False

    def check_value(self, name, value):
        top = "" if self.maximum is None else f" and <= {self.maximum}"
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise ValueError(f"{name}: expected a whole number >= {self.minimum}{top}, got {_shown(value)}")
        if value < self.minimum or (self.maximum is not None and value > self.maximum):
            raise ValueError(f"{name}: expected a whole number >= {self.minimum}{top}, got {value}")


@dataclasses.dataclass(frozen=True)
class Number(Spec):
    """A finite real number (or, with ``array``, an array of them) in [lo, hi] (open ends as said), in ``unit``.

    Traced values are left to the function (see the module notes).
    """

    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    unit: str = ""
    optional: bool = False
    array: bool = False
    nan_ok: bool = False  # NaN marks a missing value (an empty cell)
    #: the function checks the values itself, with its own messages (the door: that they are numbers);
    #: ``lo``, ``hi`` still say what it accepts
    deferred: bool = False
    #: the parameter whose value the function's message names this one by (None: this one's name)
    reported_as: str | None = None
    #: words accepted in place of a number (``"free"``: a parameter to be fitted rather than held)
    choices: tuple = ()
    #: with ``array``: an empty array is accepted (a fit with every parameter held has none to vary)
    empty_ok: bool = False

    def describe(self) -> str:
        words = "".join(f" or {c!r}" for c in self.choices)
        return self._describe_number() + words

    def _describe_number(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        if math.isinf(self.hi) or math.isinf(self.lo):
            if math.isinf(self.hi) and math.isinf(self.lo):
                return f"a finite number{unit}"
            side = (">" if self.lo_open else ">=", self.lo) if math.isinf(self.hi) else \
                ("<" if self.hi_open else "<=", self.hi)
            return f"a finite number {side[0]} {side[1]:g}{unit}"
        left, right = "(" if self.lo_open else "[", ")" if self.hi_open else "]"
        return f"a finite number in {left}{self.lo:g}, {self.hi:g}{right}{unit}"

    def check_value(self, name, value):
        if _traced(value) or (isinstance(value, str) and value in self.choices):
            return
        if isinstance(value, (bool, np.bool_, str, bytes)):
            raise ValueError(f"{name}: expected {self.describe()}, got {_shown(value)}")
        array = _concrete_or_refused(name, value, self.describe())
        if array is None:
            return
        if array.ndim and not self.array:
            raise ValueError(f"{name}: expected one number, got an array of shape {array.shape}")
        if array.size == 0 and not (self.array and self.empty_ok):
            raise ValueError(f"{name}: expected {self.describe()}, got an empty array")
        if self.deferred:
            return
        bad = (~np.isfinite(array) & ~(self.nan_ok & np.isnan(array))) | (array < self.lo) | (array > self.hi)
        bad |= (array <= self.lo) if self.lo_open else False
        bad |= (array >= self.hi) if self.hi_open else False
        if np.any(bad):
            raise ValueError(f"{name}: expected {self.describe()}, got {float(array[bad].flat[0]):g}")


@dataclasses.dataclass(frozen=True)
class Choice(Spec):
    """One of ``options`` (compared exactly: ``"Carried"`` is not ``"carried"``)."""

    options: tuple
    optional: bool = False

    def check_value(self, name, value):
        if not isinstance(value, str) or value not in self.options:
            raise ValueError(f"{name}: expected one of {', '.join(map(repr, self.options))}, got {_shown(value)}")


@dataclasses.dataclass(frozen=True)
class Image(Spec):
    """A 2-D array of real numbers, (rows, columns) with at least ``min_rows``, ``min_columns``; finite where concrete."""

    min_rows: int = 1
    min_columns: int = 2
    optional: bool = False

    def check_value(self, name, value):
        array = _concrete_or_refused(name, value, "a 2-D array of heights")
        if array is None:
            return
        if array.ndim != 2:
            raise ValueError(f"{name}: expected an image (n_rows, n_cols), got shape {array.shape}")
        if array.shape[0] < self.min_rows or array.shape[1] < self.min_columns:
            raise ValueError(f"{name}: an image of {array.shape[0]} x {array.shape[1]} pixels is too small "
                             f"(at least {self.min_rows} x {self.min_columns})")
        if not np.all(np.isfinite(array)):
            row, col = np.argwhere(~np.isfinite(array))[0]
            raise ValueError(f"{name}: a pixel is not finite (NaN or inf at row {row}, column {col}); "
                             "fill or crop it first")


@dataclasses.dataclass(frozen=True)
class Instance(Spec):
    """An instance of one of the classes named by ``types`` ('module:Class', imported when first checked)."""

    types: tuple
    optional: bool = False
    then: object = None  # a further check(name, value), e.g. validate_scene

    def check_value(self, name, value):
        classes = tuple(_resolve(t) for t in self.types)
        if not isinstance(value, classes):
            wanted = " or ".join(c.__name__ for c in classes)
            raise ValueError(f"{name}: expected an instance of {wanted}, got {type(value).__name__}")
        if self.then is not None:
            self.then(name, value)


@functools.lru_cache(maxsize=None)
def _resolve(target: str):
    module, _, attr = target.partition(":")
    return getattr(__import__(module, fromlist=[attr]), attr)


@dataclasses.dataclass(frozen=True)
class Path(Spec):
    """A file name: a non-empty str or os.PathLike (whether it exists is the reader's to say, naming the file)."""

    optional: bool = False

    def check_value(self, name, value):
        if not isinstance(value, (str, os.PathLike)) or not str(os.fspath(value)).strip():
            raise ValueError(f"{name}: expected a file name, got {_shown(value)}")


@dataclasses.dataclass(frozen=True)
class Text(Spec):
    """Any str."""

    optional: bool = False

    def check_value(self, name, value):
        if not isinstance(value, str):
            raise ValueError(f"{name}: expected a string, got {_shown(value)}")


@dataclasses.dataclass(frozen=True)
class Callback(Spec):
    """A bool, or a callable (a progress report or a map of one number to another)."""

    optional: bool = True
    flag: bool = True

    def check_value(self, name, value):
        if not (callable(value) or (self.flag and isinstance(value, (bool, np.bool_)))):
            raise ValueError(f"{name}: expected {'True, False or ' if self.flag else ''}a function, "
                             f"got {_shown(value)}")


@dataclasses.dataclass(frozen=True)
class Pair(Spec):
    """An instance of ``types`` or a pair (x, values) of sequences (what they hold is the function's to check)."""

    types: tuple
    optional: bool = True

    def check_value(self, name, value):
        if isinstance(value, tuple(_resolve(t) for t in self.types)):
            return
        if not isinstance(value, (tuple, list)) or len(value) != 2:
            raise ValueError(f"{name}: expected a pair (x_nm, values) of arrays, got {_shown(value)}")


def check_arguments(function: str, arguments: dict) -> None:
    """Check ``arguments`` (parameter -> value) against ``function``'s row of :data:`ACCEPTS`."""
    row = ACCEPTS[function]
    for name, value in arguments.items():
        if name in row:
            row[name].check(name, value)


def accepts(public_name: str | None = None, /, **specs):
    """Declare a public function's row of :data:`ACCEPTS` and check its arguments at every call.

    ``public_name``: how users call it (default ``module.function``). Every parameter
    of the function needs a spec (a ``**`` catch-all excepted).
    """

    def declare(function):
        signature = inspect.signature(function)
        parameters = [p for p in signature.parameters if signature.parameters[p].kind is not
                      inspect.Parameter.VAR_KEYWORD]
        missing = set(parameters) - set(specs)
        if missing or set(specs) - set(parameters):
            raise TypeError(f"accepts({function.__name__}): specs and parameters differ: {sorted(missing)} "
                            f"{sorted(set(specs) - set(parameters))}")
        key = public_name or f"{function.__module__}.{function.__name__}"
        ACCEPTS[key] = dict(specs)

        @functools.wraps(function)
        def checked(*args, **kwargs):
            bound = signature.bind(*args, **kwargs)
            bound.apply_defaults()
            check_arguments(key, bound.arguments)
            return function(*args, **kwargs)

        checked.accepts = key
        return checked

    return declare


#: the specs many rows share (a scene's own spec, which validates it, is :data:`rippljax.model.scene.SCENE`)
SOLVER = Instance(("rippljax.solvers.base:AbstractTipSolver",), optional=True)
LAYOUT = Instance(("rippljax.solvers.layout:Layout",), optional=True)
PILEUP_FACTOR = Number(0.0, 1.0, hi_open=True, array=True)
