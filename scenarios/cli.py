"""Command-line pieces shared by the batch commands (``generate``, ``build_map``, ``benchmark``,
``sweep``), so that the same option means the same thing, with the same help, everywhere."""

from __future__ import annotations

import argparse
import os

from sim.bno055 import PRESET_NAMES


def csv_list(text: str) -> tuple[str, ...]:
    """``"p1, p2,"`` -> ``("p1", "p2")``: a comma-separated option value, blanks dropped."""
    return tuple(v.strip() for v in text.split(",") if v.strip())


def add_sensor_option(parser: argparse.ArgumentParser) -> None:
    """``--sensor PRESET`` (default ``bno055``); the value is validated by ``sim.bno055.preset``."""
    parser.add_argument("--sensor", default="bno055",
                        help=f"sensor preset, one of {', '.join(PRESET_NAMES)} (default bno055)")


def add_executor_options(parser: argparse.ArgumentParser) -> None:
    """``--workers N | --scheduler ADDRESS`` (``scenarios.executors``) and ``--no-progress``."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                       help="local worker processes (default: the CPU count; 1 runs in this "
                            "process)")
    where.add_argument("--scheduler", default=None,
                       help="Dask scheduler address, e.g. tcp://host:8786")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
