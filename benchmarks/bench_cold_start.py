"""What a first run costs with an empty compile cache, and what each later command adds.

Run: ``python benchmarks/bench_cold_start.py`` (10 minutes or so on two cores, which it needs
to itself: another job's load doubles the figures). With an empty ``NUMBA_CACHE_DIR`` (a
temporary folder) it times, as a new user would run them, each command twice, cold then warm:

1. ``hybridctl run ur5-plane --t-end 1`` (the first run: everything compiles);
2. ``hybridctl compare ur5-plane --t-end 1`` (every controller: each new law compiles);
3. ``hybridctl run ur5-plane --world realistic --t-end 1`` (a new plant, sensor, encoders);

then, with another empty cache, ``hybridctl paper`` twice, and ``hybridctl run ur5-plane
--t-end 1 --no-replay -q`` twice. Printed: each wall time [s] and, for 2 and 3, what the cold
run adds beyond the warm one.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

UR5 = ["run", "ur5-plane", "--t-end", "1"]


def timed(arguments: list[str], cache: Path, out: Path) -> float:
    """Wall time [s] of ``python -m hybridctl ARGUMENTS --out OUT`` with this cache folder."""
    environment = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "hybridctl", *arguments, "--out", str(out)],
        env=environment,
        capture_output=True,
        text=True,
    )
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(arguments)} failed: {done.stderr.strip()[-500:]}")
    return seconds


def main() -> None:
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        cache = root / "cache"
        print(f"{'command':<58} {'cold [s]':>9} {'warm [s]':>9} {'added [s]':>10}")
        for label, arguments in (
            ("run ur5-plane --t-end 1 (the first run)", UR5),
            ("compare ur5-plane --t-end 1", ["compare", "ur5-plane", "--t-end", "1"]),
            ("run ur5-plane --world realistic --t-end 1", [*UR5, "--world", "realistic"]),
        ):
            out = root / label.split(" (")[0].replace(" ", "_")
            cold, warm = timed(arguments, cache, out), timed(arguments, cache, out)
            added = "" if arguments is UR5 else f"{cold - warm:10.1f}"
            print(f"{label:<58} {cold:9.1f} {warm:9.1f} {added}")
        cache = root / "cache-paper"
        out = root / "paper"
        cold, warm = timed(["paper"], cache, out), timed(["paper"], cache, out)
        print(f"{'paper (an empty cache again)':<58} {cold:9.1f} {warm:9.1f}")
        quiet = [*UR5, "--no-replay", "-q"]
        cold, warm = timed(quiet, cache, root / "quiet"), timed(quiet, cache, root / "quiet")
        label = "run ur5-plane --t-end 1 --no-replay -q (after paper)"
        print(f"{label:<58} {cold:9.1f} {warm:9.1f}")


if __name__ == "__main__":
    main()
