"""``python -m scenarios.check_dataset DIR``: verify a dataset against its manifest, file by file.

Reads every file, and compares ``dataset.json``, the manifest and the folder:

* ``manifest.json`` and ``dataset.json`` exist, are JSON objects, and the manifest's ``request``
  equals ``dataset.json``; the manifest's ``files`` is a list of entries with ``file``, ``rows``
  and ``sha256``, no file listed twice;
* the files listed are exactly the trials ``dataset.json`` asks for (``scenarios.generate.
  plan_trials``), and exactly the Parquet files in ``trials/``;
* each file's SHA-256 and row count match, and it is a readable recording of its own trial key
  (``scenarios.generate.verify_trial``).

Exit status 0 when all holds; 1 with one line per defect otherwise; 2 for a folder that cannot
be checked at all (missing, not a dataset).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from psm.errors import PsmTestbedError, run_command
from scenarios.cli import add_common_options

EXIT_DEFECTS = 1


def _read_json(path: Path, problems: list[str]) -> dict | None:
    try:
        data = json.loads(path.read_text("utf-8"))
    except FileNotFoundError:
        problems.append(f"{path.name}: missing")
        return None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        problems.append(f"{path.name}: unreadable or not JSON ({type(exc).__name__})")
        return None
    if not isinstance(data, dict):
        problems.append(f"{path.name}: must be a JSON object, got {type(data).__name__}")
        return None
    return data


def _planned_names(request: dict, problems: list[str]) -> set[str] | None:
    from scenarios.dataset import REQUEST_FILE
    from scenarios.generate import GenerateRequest, file_name, plan_trials

    fields = ("participants", "speeds", "trials", "perturb_share", "seed", "sensor")
    try:
        req = GenerateRequest(**{k: tuple(request[k]) if isinstance(request[k], list)
                                 else request[k] for k in fields})
    except (KeyError, TypeError, ValueError) as exc:
        problems.append(f"{REQUEST_FILE}: not a valid generate request ({exc})")
        return None
    return {file_name(k) for k in plan_trials(req)}


def verify_dataset(folder: Path) -> tuple[dict | None, list[str]]:
    """(the manifest or None, every defect found) of the dataset in ``folder``."""
    from scenarios.dataset import (
        MANIFEST_FILE,
        MANIFEST_VERSION,
        REQUEST_FILE,
        TRIALS_DIR,
        sha256_of,
    )
    from scenarios.generate import verify_trial
    from sim.trial import TrialKey

    if not folder.is_dir():
        raise PsmTestbedError(f"{folder}: not a folder")
    problems: list[str] = []
    manifest = _read_json(folder / MANIFEST_FILE, problems)
    request = _read_json(folder / REQUEST_FILE, problems)
    if manifest is None:
        return None, problems
    if manifest.get("manifest_version") != MANIFEST_VERSION:
        problems.append(f"{MANIFEST_FILE}: manifest_version "
                        f"{manifest.get('manifest_version')!r}, this version reads "
                        f"{MANIFEST_VERSION}")
    if request is not None and manifest.get("request") != request:
        changed = sorted(k for k in set(request) | set(manifest.get("request") or {})
                         if request.get(k) != (manifest.get("request") or {}).get(k))
        problems.append(f"{REQUEST_FILE} differs from the manifest's request "
                        f"({', '.join(changed) or 'request missing'})")
    files = manifest.get("files")
    if not isinstance(files, list):
        problems.append(f"{MANIFEST_FILE}: 'files' must be a list of entries, got "
                        f"{type(files).__name__ if 'files' in manifest else 'nothing'}")
        files = []
    entries = {}
    for i, e in enumerate(files):
        if not (isinstance(e, dict) and isinstance(e.get("file"), str)
                and isinstance(e.get("rows"), int) and isinstance(e.get("sha256"), str)):
            problems.append(f"{MANIFEST_FILE}: files[{i}] lacks file/rows/sha256")
        elif e["file"] in entries:
            problems.append(f"{MANIFEST_FILE}: {e['file']} listed twice")
        else:
            entries[e["file"]] = e
    planned = _planned_names(request, problems) if request is not None else None
    if planned is not None:
        problems += [f"trial asked for by {REQUEST_FILE} but not in the manifest: {n}"
                     for n in sorted(planned - set(entries))]
        problems += [f"manifest lists a trial {REQUEST_FILE} does not ask for: {n}"
                     for n in sorted(set(entries) - planned)]
    trials = folder / TRIALS_DIR
    present = {p.name for p in trials.glob("*.parquet")} if trials.is_dir() else set()
    problems += [f"missing file {n}" for n in sorted(set(entries) - present)]
    problems += [f"file not in the manifest: {n}" for n in sorted(present - set(entries))]
    for name, e in sorted(entries.items()):
        path = trials / name
        if name not in present:
            continue
        if sha256_of(path) != e["sha256"]:
            problems.append(f"{name}: SHA-256 differs from the manifest")
        try:
            key = TrialKey(**{k: e[k] for k in ("participant", "speed", "seed", "trial",
                                                 "perturb")})
        except (KeyError, TypeError, ValueError):
            problems.append(f"{name}: manifest entry lacks its trial key")
            continue
        why = verify_trial(path, key)
        if why is not None:
            problems.append(f"{name}: {why}")
            continue
        import pyarrow.parquet as pq

        if pq.read_metadata(path).num_rows != e["rows"]:
            problems.append(f"{name}: row count differs from the manifest")
    return manifest, problems


def _main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m scenarios.check_dataset", description=__doc__.splitlines()[0]
    )
    parser.add_argument("dataset", type=Path, help="dataset folder (holds manifest.json)")
    add_common_options(parser)
    args = parser.parse_args(argv)
    manifest, problems = verify_dataset(args.dataset)
    if problems:
        for p in problems:
            print(f"{args.dataset}: {p}", file=sys.stderr)
        print(f"FAILED: {len(problems)} defect(s)", file=sys.stderr)
        return EXIT_DEFECTS
    rows = sum(e["rows"] for e in manifest["files"])
    print(f"ok: {len(manifest['files'])} files, {rows} rows, every file readable and its SHA-256 "
          f"matches; dataset.json and the manifest agree")
    return 0


def main(argv: list[str] | None = None) -> int:
    return run_command(_main, argv, prog="scenarios.check_dataset")


if __name__ == "__main__":
    sys.exit(main())
