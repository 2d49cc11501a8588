"""Command line: ``rippljax simulate|sweep|critical|regimes|fit|measure|fit-profile|raster`` (also ``python -m rippljax``).

This module only parses and dispatches: each command lives in its own module
(``add_parser(subparsers)`` and ``run(args) -> int``), physics and input
validation live in the library. Bad input exits with code 2 and one line on
stderr naming the flag, file, line or column; warnings of the numerical
libraries are held back (:func:`quiet_libraries`), a closed stdout pipe ends
the command quietly, and an unforeseen exception is one line (exit code 1),
not a traceback.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import sys
import warnings

import numpy as np

from . import fit, measure, raster, simulate, sweep
from .common import InputError, Parser, flag_message, use_every_cpu_core

#: command name -> the module that implements it
COMMANDS = {
    "simulate": simulate,
    "sweep": sweep,
    "critical": sweep,
    "regimes": sweep,
    "fit": fit,
    "measure": measure,
    "fit-profile": measure,
    "raster": raster,
}


def build_parser():
    parser = Parser(prog="rippljax", description="Differentiable simulator of AFM-tip nano-ripples (Gnecco et al. 2015).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for module in dict.fromkeys(COMMANDS.values()):
        module.add_parser(sub)
    return parser


#: Commands whose work is batched: they shard over all local devices.
BATCHED_COMMANDS = ("sweep", "critical", "regimes")


#: Loggers of the numerical libraries, held at CRITICAL while a command runs (JAX's backend
#: notes, matplotlib's font-cache and config notes are noise on a user's terminal, and so is
#: the traceback JAX logs when a callback fails: the command reports that error in one line).
QUIET_LOGGERS = ("jax", "jax._src.xla_bridge", "absl", "matplotlib", "equinox", "diffrax")


@contextlib.contextmanager
def quiet_libraries():
    """No warning of NumPy, JAX/XLA or matplotlib reaches stderr while a command runs.

    Warnings (RuntimeWarning of NumPy, JAX's UserWarnings, matplotlib's) are
    dropped, floating-point errors of NumPy are not reported (the commands check
    their results: a non-finite value is refused or printed as null), the
    libraries' loggers are held at CRITICAL, and XLA's C++ log at errors, before
    its backend starts.
    """
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    loggers = [logging.getLogger(name) for name in QUIET_LOGGERS]
    levels = [logger.level for logger in loggers]
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        for logger in loggers:
            logger.setLevel(logging.CRITICAL)
        try:
            yield
        finally:
            for logger, level in zip(loggers, levels):
                logger.setLevel(level)


def _error(message: str, code: int = 2) -> int:
    sys.stderr.write(f"rippljax: error: {' '.join(str(message).split())}\n")
    return code


def _stdout_gone() -> int:
    """The reader of stdout went away (``rippljax ... | head``): stop quietly, as ``cat`` does."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # so that the interpreter's last flush finds nothing to write
    except (OSError, ValueError, AttributeError, io.UnsupportedOperation):
        pass
    return 1


def main(argv=None) -> int:
    """Run one command; 0 on success, 2 with one line on stderr for bad input, never a traceback."""
    try:
        with quiet_libraries():
            return _main(argv)
    except BrokenPipeError:
        return _stdout_gone()
    except KeyboardInterrupt:
        sys.stderr.write("rippljax: interrupted\n")
        return 130


def _main(argv) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "accuracy", None) == "precise":
        args.x64 = True  # the preset is float64
    if args.command in BATCHED_COMMANDS:
        use_every_cpu_core()
    try:
        code = COMMANDS[args.command].run(args)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return code
    except InputError as error:
        return _error(str(error))
    except ValueError as error:  # from the library's own validation: its parameter names become the flags
        return _error(flag_message(error))
    except MemoryError:
        return _error(f"{args.command}: out of memory; use a smaller input (a shorter line, fewer points, "
                      "a smaller image)")
    except BrokenPipeError:
        raise
    except Exception as error:  # noqa: BLE001 - the last resort: one line, never a traceback
        if os.environ.get("RIPPLJAX_TRACEBACK"):
            raise
        text = " ".join(str(error).split())[:300]
        if "RESOURCE_EXHAUSTED" in text or "out of memory" in text.lower():
            return _error(f"{args.command}: out of memory ({text[:120]}); use a smaller input")
        sys.stderr.write(f"rippljax: internal error: {type(error).__name__}: {text} "
                         "(set RIPPLJAX_TRACEBACK=1 to see where)\n")
        return 1


if __name__ == "__main__":
    sys.exit(main())
