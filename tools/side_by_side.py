"""Summary of alternating `fleetmpc bench --json` runs (tools/bench.sh, bench_arch.sh, bench_map.sh).

Input lines: CASE <TAB> VARIANT <TAB> JSON, one per run, in the order they ran. For each case and
variant: the median over runs of each run's median and p99, the largest max, the median of the
runs' median GMRES iterations (when reported), and the ratio of medians against the baseline
variant (--baseline, default: the last variant seen). A `bench --drones` result contributes its
pruning-on run.
"""
import argparse
import json
import statistics


def run_of(j):
    return next(r for r in j["runs"] if r["pruning"]) if "runs" in j else j


def iterations(r):
    if "gmres_iterations" in r:
        return r["gmres_iterations"]["median"]
    return r.get("gmres_iterations_median")


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("file")
    ap.add_argument("--baseline", help="variant the ratios are against (default: the last one)")
    ap.add_argument("--case-title", default="case")
    a = ap.parse_args()
    rows, cases, variants = {}, [], []
    for line in open(a.file):
        case, variant, j = line.rstrip("\n").split("\t", 2)
        if case not in cases:
            cases.append(case)
        if variant not in variants:
            variants.append(variant)
        rows.setdefault((case, variant), []).append(run_of(json.loads(j)))
    base = a.baseline or variants[-1]
    width = max(len(a.case_title), *(len(c) for c in cases))
    vwidth = max(7, *(len(v) for v in variants))
    print("%-*s %-*s %10s %10s %10s %6s %7s" % (width, a.case_title, vwidth, "variant",
                                                "median_us", "p99_us", "max_us", "iters", "ratio"))
    for case in cases:
        med = {v: statistics.median(r["solve_us"]["median"] for r in rows[(case, v)])
               for v in variants if (case, v) in rows}
        for v in variants:
            rs = rows.get((case, v))
            if not rs:
                continue
            p99 = statistics.median(r["solve_us"]["p99"] for r in rs)
            mx = max(r["solve_us"]["max"] for r in rs)
            its = [i for i in (iterations(r) for r in rs) if i is not None]
            it = "%6.0f" % statistics.median(its) if its else "%6s" % "-"
            ratio = "%7.2f" % (med[v] / med[base]) if base in med else "%7s" % "-"
            print("%-*s %-*s %10.2f %10.2f %10.1f %s %s" % (width, case, vwidth, v, med[v], p99, mx,
                                                            it, ratio))
    print("(%d runs of each, alternating)" % len(next(iter(rows.values()))))


if __name__ == "__main__":
    main()
