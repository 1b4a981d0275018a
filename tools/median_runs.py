#!/usr/bin/env python3
"""Merges repeated `fleetmpc bench --drones ... --json` runs into one result of the same shape:
per (drones, pruning, kmax), the median over runs of each run's median, p99 and residual median, the
largest max, and the median of the other numbers. Timings here are noisy; one run is not a
measurement.

Usage: /usr/bin/python3 tools/median_runs.py OUT.json RUN1.json RUN2.json ...
"""
import json
import statistics
import sys


def main(argv):
    if len(argv) < 3:
        print("usage: median_runs.py OUT.json RUN.json ...", file=sys.stderr)
        return 2
    results = [json.load(open(p)) for p in argv[2:]]
    groups = {}
    for res in results:
        for r in res["runs"]:
            groups.setdefault((r["drones"], r["pruning"], r.get("kmax")), []).append(r)
    runs = []
    for key in sorted(groups, key=lambda k: (k[0], not k[1], k[2] or 0)):
        rs = groups[key]
        out = dict(rs[0])
        out["solve_us"] = {
            "median": statistics.median(r["solve_us"]["median"] for r in rs),
            "p99": statistics.median(r["solve_us"]["p99"] for r in rs),
            "max": max(r["solve_us"]["max"] for r in rs),
        }
        for k, v in rs[0].items():
            if isinstance(v, (int, float)) and not isinstance(v, bool) and k != "drones":
                out[k] = statistics.median(r[k] for r in rs)
        out["repeats"] = len(rs)
        runs.append(out)
    merged = dict(results[0])
    merged["runs"] = runs
    with open(argv[1], "w") as f:
        json.dump(merged, f)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
