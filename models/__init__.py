"""MJCF models of the testbed (menagerie style). ``MODEL_DIR`` is where the XML files live."""

from pathlib import Path

MODEL_DIR: Path = Path(__file__).resolve().parent
