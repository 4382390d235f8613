"""``python -m scenarios.bench``: the former name of the speed report, ``scenarios.speed``.

Kept so that existing commands and imports work; it runs and re-exports ``scenarios.speed``.
"""

from __future__ import annotations

import sys

from scenarios import speed
from scenarios.speed import *  # noqa: F403 (the alias re-exports the speed report)


def main(argv: list[str] | None = None) -> int:
    """``scenarios.speed.main``: the speed report under its former name."""
    return speed.main(argv)


if __name__ == "__main__":
    sys.exit(main())
