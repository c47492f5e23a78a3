"""Measure how far today's runs are from the golden traces, signal by signal.

    python tests/golden/spread.py                          # this CPU's code generation
    NUMBA_CPU_NAME=generic python tests/golden/spread.py   # numba's generic x86-64 target

prints, for every golden case and signal, the deviation that ``tests/test_golden.py`` bounds:
max |actual − golden| over the trace divided by max |golden| over the trace (a trace's own
scale, so that a signal near zero at one sample does not make the bound meaningless there).
``--json FILE`` also writes the figures. The golden tolerance
(:data:`golden.compare.TRACE_TOLERANCE`) was chosen from these figures on two CPUs and two code
generations (docs/design.md, "Golden traces").
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from golden.compare import golden_cases, trace_deviations


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="also write the deviations to this file")
    args = parser.parse_args()
    target = os.environ.get("NUMBA_CPU_NAME", "host")
    figures: dict[str, dict[str, float]] = {}
    for name, run in golden_cases():
        deviations = trace_deviations(*run())
        figures[name] = deviations
        worst = max(deviations, key=lambda s: deviations[s])
        print(f"{name:32s} worst {worst:14s} {deviations[worst]:.2e}")
    overall = max(max(d.values()) for d in figures.values())
    print(f"NUMBA_CPU_NAME={target}: largest deviation {overall:.2e}")
    if args.json:
        args.json.write_text(json.dumps({"target": target, "deviations": figures}, indent=1))


if __name__ == "__main__":
    main()
