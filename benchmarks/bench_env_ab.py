"""A/B of ``bench_env.py`` across source trees, interleaved (for a shared machine).

    python benchmarks/bench_env_ab.py --trees /path/to/old /path/to/new . [--rounds 5] [--nice 10]

Runs each tree's own ``benchmarks/bench_env.py --missions N --skip-pettingzoo`` with
``PYTHONPATH=<tree>`` (and its own numba cache), the trees in turn, ``--rounds`` times, all at the
same ``nice``; then prints, per tree and measure, the median of the runs' CPU figures and their
range. Interleaving spreads the machine's load over every tree alike; on a shared machine quote
the CPU medians (and the load average, printed per round).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import statistics
import subprocess
import tempfile

MEASURES = ("whole mission, median", "decision step w/o planner, median", "decision step w/o planner, p90",
            "policy act, median")
_ROW = re.compile(r"^(?P<label>[a-z][\w ,/]+?)\s+(?P<wall>[\d.]+) (?P<unit>ms|us)\s+(?P<cpu>[\d.]+) (?:ms|us)")


def run_once(tree: str, missions: int, nice: int, cache: str) -> dict[str, tuple[float, str]]:
    """One ``bench_env.py`` run of ``tree``: measure -> (CPU figure, unit)."""
    env = {**os.environ, "PYTHONPATH": os.path.abspath(tree),
           "NUMBA_CACHE_DIR": f"{cache}-{hashlib.sha1(os.path.abspath(tree).encode()).hexdigest()[:10]}"}
    cmd = ["nice", "-n", str(nice), "python", "benchmarks/bench_env.py", "--missions", str(missions),
           "--skip-pettingzoo"]
    out = subprocess.run(cmd, env=env, cwd=tree, check=True, capture_output=True, text=True).stdout
    rows = {}
    for line in out.splitlines():
        m = _ROW.match(line)
        if m and m["label"] in MEASURES:
            rows[m["label"]] = (float(m["cpu"]), m["unit"])
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trees", nargs="+", required=True, help="source trees (each a PYTHONPATH root with benchmarks/)")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--missions", type=int, default=30)
    p.add_argument("--nice", type=int, default=10)
    p.add_argument("--numba-cache", default=os.path.join(tempfile.gettempdir(), "numba-ab"))
    a = p.parse_args()
    runs: dict[str, list[dict]] = {t: [] for t in a.trees}
    for i in range(a.rounds):
        print(f"round {i + 1}: load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}", flush=True)
        for tree in a.trees:
            runs[tree].append(run_once(tree, a.missions, a.nice, a.numba_cache))
    print(f"\nCPU medians over {a.rounds} interleaved runs (range), bench_env.py --missions {a.missions}")
    print(f"{'measure':<36}" + "".join(f"{os.path.basename(os.path.abspath(t)):>24}" for t in a.trees))
    for measure in MEASURES:
        cells = []
        for tree in a.trees:
            values = [r[measure][0] for r in runs[tree] if measure in r]
            unit = next((r[measure][1] for r in runs[tree] if measure in r), "")
            cells.append(f"{statistics.median(values):.1f} ({min(values):.1f}-{max(values):.1f}) {unit}"
                         if values else "-")
        print(f"{measure:<36}" + "".join(f"{c:>24}" for c in cells))


if __name__ == "__main__":
    main()
