"""Command line: ``rippljax simulate|sweep|critical|regimes|fit|measure|fit-profile`` (also ``python -m rippljax``).

This module only parses and dispatches: each command lives in its own module
(``add_parser(subparsers)`` and ``run(args) -> int``), physics and input
validation live in the library. Bad input exits with code 2 and one line on
stderr naming the flag, file, line or column.
"""

from __future__ import annotations

import sys

from . import fit, measure, simulate, sweep
from .common import InputError, Parser, use_every_cpu_core

#: command name -> the module that implements it
COMMANDS = {
    "simulate": simulate,
    "sweep": sweep,
    "critical": sweep,
    "regimes": sweep,
    "fit": fit,
    "measure": measure,
    "fit-profile": measure,
}


def build_parser():
    parser = Parser(prog="rippljax", description="Differentiable simulator of AFM-tip nano-ripples (Gnecco et al. 2015).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for module in dict.fromkeys(COMMANDS.values()):
        module.add_parser(sub)
    return parser


#: Commands whose work is batched: they shard over all local devices.
BATCHED_COMMANDS = ("sweep", "critical", "regimes")


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "accuracy", None) == "precise":
        args.x64 = True  # the preset is float64
    if args.command in BATCHED_COMMANDS:
        use_every_cpu_core()
    try:
        return COMMANDS[args.command].run(args)
    except InputError as error:
        sys.stderr.write(f"rippljax: error: {error}\n")
        return 2
    except ValueError as error:  # from the library's own validation
        sys.stderr.write(f"rippljax: error: {error}\n")
        return 2
    return 2


if __name__ == "__main__":
    sys.exit(main())
