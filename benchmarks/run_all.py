"""Run every benchmark in this folder (``bench_*.py``) one after the other.

Usage: ``python benchmarks/run_all.py [--quick]``. Each benchmark prints its own table with
ratios against a baseline measured in the same run; the exit code is non-zero if any failed.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def main() -> int:
    here = Path(__file__).parent
    extra = sys.argv[1:]
    failed = []
    for bench in sorted(here.glob("bench_*.py")):
        print(f"\n# {bench.name}", flush=True)
        rc = subprocess.call([sys.executable, str(bench), *extra])
        if rc:
            failed.append(bench.name)
    if failed:
        print("\nfailed:", ", ".join(failed))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
