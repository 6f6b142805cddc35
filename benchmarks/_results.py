"""Where the benchmarks keep their numbers: ``benchmarks/results/<name>_<time>.json``."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / 'benchmarks' / 'results'
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def save(name: str, results: dict) -> Path:
    """Write ``results`` as a new JSON file (atomic, never over an earlier run)."""
    from feeddrive_ros.io.axis_yaml import write_text_atomic
    path = RESULTS / f'{name}_{time.strftime("%Y%m%d-%H%M%S")}.json'
    write_text_atomic(path, json.dumps(results, indent=2))
    print(f'wrote {path}')
    return path
