"""The sweep's speed: a two-link delay sweep of 6 values x 3 controllers x both directions (36
thresholds) on the local engine, from an empty cache, and each threshold's own time.

    python bench/sweep_speed.py [--jobs 2] [--out /tmp/sweep_speed]

Prints the wall time of the whole sweep (the goal: 10 minutes or less on 2 cores) and the
slowest thresholds (the goal: 30 s or less each, on one core).
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("/tmp/sweep_speed"))
    args = parser.parse_args()
    shutil.rmtree(args.out, ignore_errors=True)
    began = time.perf_counter()
    subprocess.run([sys.executable, "-m", "pinbal.cli", "sweep", "--body", "two_link", "--param", "delay",
                    "--values", "0,40,80,120,160,200", "--controllers", "ddp,ddp-aware,lqr", "--direction", "both",
                    "--out", str(args.out), "--jobs", str(args.jobs), "--no-figure"], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - began
    rows = json.loads((args.out / "sweep.json").read_text())["rows"]
    print(f"{len(rows)} thresholds in {wall:.0f} s on {args.jobs} workers")
    for row in sorted(rows, key=lambda r: -r["seconds"])[:5]:
        print(f"  {row['value']:g} ms {row['controller']} {row['direction']:+d}: {row['seconds']:.1f} s, "
              f"{row['probes']} probes, balances {row['balanced']}")


if __name__ == "__main__":
    main()
