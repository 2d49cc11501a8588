"""The ``rippljax`` command line: parses and formats; physics and validation live in the library."""

from .main import build_parser, main

__all__ = ["build_parser", "main"]
