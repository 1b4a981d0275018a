#!/usr/bin/env python3
"""Log-log plot of `fleetmpc bench --drones ... --json`: solve time per update against fleet size,
pruning on and off, median with the p99 as a band, and a slope-1 guide (linear in M).

Usage: /usr/bin/python3 tools/plot_bench_fleet.py BENCH.json OUT.png
"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(argv):
    if len(argv) != 3:
        print("usage: plot_bench_fleet.py BENCH.json OUT.png", file=sys.stderr)
        return 2
    try:
        with open(argv[1]) as f:
            runs = json.load(f)["runs"]
    except (OSError, ValueError, KeyError) as e:
        print(f"plot_bench_fleet.py: {argv[1]}: {e}", file=sys.stderr)
        return 1
    # Several kmax (bench --kmax 6,10): the plot shows the smallest (the fleets' 6).
    kmin = min(r.get("kmax", 0) for r in runs)
    runs = [r for r in runs if r.get("kmax", 0) == kmin]
    fig, ax = plt.subplots(figsize=(7.5, 5.5), constrained_layout=True)
    for pruning, color in ((True, "C0"), (False, "C3")):
        rs = sorted((r for r in runs if r["pruning"] == pruning or r["drones"] == 1),
                    key=lambda r: r["drones"])
        if not rs:
            continue
        m = [r["drones"] for r in rs]
        med = [r["solve_us"]["median"] for r in rs]
        p99 = [r["solve_us"]["p99"] for r in rs]
        ax.plot(m, med, "o-", color=color, label=f"median, pruning {'on' if pruning else 'off'}")
        ax.fill_between(m, med, p99, color=color, alpha=0.15, label=f"to p99, pruning {'on' if pruning else 'off'}")
    ms = sorted({r["drones"] for r in runs})
    base = next(r["solve_us"]["median"] for r in runs if r["drones"] == ms[0])
    ax.plot(ms, [base * m / ms[0] for m in ms], "k:", lw=1, label="linear in M")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("drones M")
    ax.set_ylabel("solve time per update [us]")
    n = runs[0]["updates"]
    ax.set_title(f"fleetmpc bench --drones: antipodal circles, {n} updates each")
    ax.grid(True, which="both", lw=0.4, alpha=0.5)
    ax.legend(fontsize=8)
    fig.savefig(argv[2], dpi=110)
    print(f"wrote {argv[2]}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
