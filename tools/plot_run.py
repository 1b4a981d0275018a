#!/usr/bin/env python3
"""Plots of one fleetmpc run directory (written by `fleetmpc run --out DIR`).

Usage: /usr/bin/python3 tools/plot_run.py DIR

Reads DIR/trajectory.csv, DIR/summary.json and, if present, DIR/obstacles.csv, and writes
  trajectory.png  states against references, inputs, solve time and residual (paper Fig. 5),
  xy_path.png     xy paths with obstacles and keep-out circles (only with obstacles.csv) and the
                  map's occupied voxels at the altitudes flown (only with map_slice.csv),
  xy_paths.png    xy paths of all drones (only with more than one drone),
  separation.png  closest pair distance per update against d_des, and solve time per update
                  (only with DIR/separation.csv, i.e. more than one drone).
Needs only the standard library and matplotlib (Agg backend). Exit status 0, 1 on a missing or
malformed input file, 2 on a bad command line, 3 when matplotlib cannot be imported.
"""
import csv
import io
import json
import math
import os
import sys

NO_MATPLOTLIB = 3  # exit status without matplotlib: `fleetmpc run` names the missing package

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
except ImportError as e:
    print(f"plot_run.py: matplotlib is missing for {sys.executable} ({e}); "
          "Debian: apt-get install python3-matplotlib", file=sys.stderr)
    sys.exit(NO_MATPLOTLIB)

TRAJ_COLS = ["t", "drone", "x", "y", "z", "psi", "vx", "vy", "u_f", "u_s", "u_z", "u_psi",
             "ref_x", "ref_y", "ref_z", "ref_psi", "solve_us", "residual"]
OBS_COLS = ["t", "obstacle", "x", "y", "z"]
SEP_COLS = ["t", "min_separation_m", "active_pairs"]
DEFAULT_KEEP_OUT_M = 1.0  # when summary.json has no "obstacle_keep_out_m"
MAX_LEGEND_DRONES = 8
KEEP_OUT = dict(fc="tab:red", ec="tab:red", alpha=0.15, lw=1.2)
KEEP_OUT_FAINT = dict(fill=False, ec="tab:red", lw=0.8, ls=":", alpha=0.45)


class InputError(Exception):
    """A missing or malformed input file; the message names the file."""


def read_text(path):
    try:
        with open(path, encoding="utf-8", newline="") as f:
            return f.read()
    except FileNotFoundError:
        raise InputError(f"{path}: missing")
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"{path}: cannot read ({e})")


def read_csv(path, columns, key):
    """CSV rows grouped by the integer column `key` (None: one group 0): {id: {column: [...]}}."""
    reader = csv.DictReader(io.StringIO(read_text(path)))
    groups = {}
    try:
        missing = [c for c in columns if c not in (reader.fieldnames or [])]
        if missing:
            raise InputError(f"{path}: missing column(s) {', '.join(missing)}")
        for row in reader:
            try:
                gid = int(row[key]) if key else 0
                vals = {c: float(row[c]) for c in columns if c != key}
            except (TypeError, ValueError):
                raise InputError(f"{path}: line {reader.line_num}: missing or non-numeric value")
            g = groups.setdefault(gid, {c: [] for c in vals})
            for c, v in vals.items():
                g[c].append(v)
    except csv.Error as e:
        raise InputError(f"{path}: malformed CSV ({e})")
    if not groups:
        raise InputError(f"{path}: no data rows")
    return groups


def load_summary(path):
    """The fields of summary.json used here; unknown keys are ignored."""
    try:
        s = json.loads(read_text(path))
    except ValueError as e:
        raise InputError(f"{path}: not valid JSON ({e})")
    if not isinstance(s, dict):
        raise InputError(f"{path}: top level is not a JSON object")
    opt = lambda v: None if v is None else float(v)  # noqa: E731
    try:
        drones = s.get("drones") or []
        return {
            "scenario": str(s["scenario"]),
            "median": float(s["solve_us"]["median"]),
            "p99": float(s["solve_us"]["p99"]),
            "min_dist": {int(d["id"]): opt(d.get("min_obstacle_distance_m")) for d in drones},
            "min_map": {int(d["id"]): opt(d.get("min_map_distance_m")) for d in drones},
            "targets": {int(d["id"]): [(float(p["target"][0]), float(p["target"][1]))
                                       for p in d.get("phases") or []] for d in drones},
            "keep_out": [float(r) for r in s.get("obstacle_keep_out_m") or []],
        }
    except KeyError as e:
        raise InputError(f"{path}: missing key {e}")
    except (IndexError, TypeError, ValueError, AttributeError) as e:
        raise InputError(f"{path}: unexpected value ({e})")


def drone_colors(n):
    cmap = plt.get_cmap("tab10" if n <= 10 else "viridis")
    return [cmap(i if n <= 10 else i / max(n - 1, 1)) for i in range(n)]


def drone_colorbar(fig, ax, ids, colors, location="right"):
    """For fleets too large for a legend: a discrete colour bar, one band per drone, labelled with
    the drone ids (at most about 20 labels)."""
    cmap = ListedColormap(colors)
    mappable = ScalarMappable(norm=BoundaryNorm(range(len(ids) + 1), cmap.N), cmap=cmap)
    bar = fig.colorbar(mappable, ax=ax, location=location, pad=0.01, fraction=0.05, aspect=40)
    step = max(1, math.ceil(len(ids) / 20))
    bar.set_ticks([k + 0.5 for k in range(0, len(ids), step)])
    bar.set_ticklabels([str(ids[k]) for k in range(0, len(ids), step)])
    bar.set_label("drone")
    bar.ax.tick_params(labelsize=7, length=0)
    return bar


def per_update(traj, col):
    """One value per control update (solve time and residual repeat on every drone's row)."""
    by_t = {}
    for d in traj.values():
        for t, v in zip(d["t"], d[col]):
            by_t.setdefault(t, v)
    return sorted(by_t), [by_t[t] for t in sorted(by_t)]


def plot_trajectory(path, traj, summary):
    ids, many = sorted(traj), len(traj) > 1
    colors = drone_colors(len(ids))
    fig, axes = plt.subplots(7, 1, sharex=True, figsize=(9, 14), constrained_layout=True)
    fig.suptitle(f"{summary['scenario']}: solve time median {summary['median']:.1f} \u00b5s, "
                 f"p99 {summary['p99']:.1f} \u00b5s")

    # Position and heading against their references (dashed); legend above the first panel.
    for ax, col, label in zip(axes, ["x", "y", "z", "psi"],
                              ["x [m]", "y [m]", "z [m]", r"$\psi$ [rad]"]):
        for i, c in zip(ids, colors):
            ax.plot(traj[i]["t"], traj[i][col], color=c, lw=1.2)
            ax.plot(traj[i]["t"], traj[i]["ref_" + col], color=c if many else "k", ls="--",
                    lw=0.9, alpha=0.8)
        ax.set_ylabel(label)
    if len(ids) <= MAX_LEGEND_DRONES:
        handles = [Line2D([], [], color=c, lw=1.2) for c in colors]
        handles.append(Line2D([], [], color="0.3" if many else "k", ls="--", lw=0.9))
        labels = ([f"drone {i}" for i in ids] if many else ["state"]) + ["reference"]
    else:
        # Many drones: colour by drone in a bar beside the state panels, line styles in the legend.
        drone_colorbar(fig, axes[:4], ids, colors)
        handles = [Line2D([], [], color="0.3", lw=1.2), Line2D([], [], color="0.3", ls="--", lw=0.9)]
        labels = [f"state ({len(ids)} drones, colour: drone id)", "reference"]
    axes[0].legend(handles, labels, loc="lower left", bbox_to_anchor=(0, 1.02),
                   ncol=min(len(labels), 5), fontsize=8, frameon=False, borderaxespad=0)

    # The four inputs in one panel: colour per input, line style per drone (up to 4).
    ax, styles = axes[4], ["-", "--", ":", "-."] if len(ids) <= 4 else ["-"]
    for k, i in enumerate(ids):
        for col, c in zip(["u_f", "u_s", "u_z", "u_psi"], drone_colors(4)):
            ax.plot(traj[i]["t"], traj[i][col], color=c, lw=1.0, ls=styles[k % len(styles)],
                    alpha=1.0 if len(ids) <= 4 else 0.5)
    for b in (-1.0, 1.0):
        ax.axhline(b, color="0.3", lw=0.6)
    ax.set_ylim(-1.3, 1.8)  # commands are clipped to the bounds: the legend sits above +1
    ax.set_ylabel("input [-]")
    ax.legend([Line2D([], [], color=c) for c in drone_colors(4)],
              ["$u_f$", "$u_s$", "$u_z$", r"$u_\psi$"], loc="upper right", ncol=4, fontsize=8,
              framealpha=0.9, borderaxespad=0.2)

    # Solve time per update with the summary's median and p99 (log if it spans > 10x).
    ax = axes[5]
    ts, solve = per_update(traj, "solve_us")
    ax.plot(ts, solve, color="C0", lw=0.8)
    for v, ls, name in ((summary["median"], "--", "median"), (summary["p99"], ":", "p99")):
        ax.axhline(v, color="k", lw=0.8, ls=ls, label=f"{name} {v:.1f} \u00b5s")
    pos = [v for v in solve if v > 0 and math.isfinite(v)]
    if pos and max(pos) > 10 * min(pos):
        ax.set_yscale("log")
        ax.yaxis.set_major_locator(LogLocator(subs=(1, 2, 5)))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.set_ylim(min(pos) / 1.5, max(pos) * 3)  # headroom for the legend
    elif pos:
        ax.set_ylim(0, max(pos) * 1.35)
    ax.set_ylabel("solve [\u00b5s]")
    ax.legend(loc="upper right", ncol=2, fontsize=8, framealpha=0.9, borderaxespad=0.2)

    # Optimality residual per update (log; values <= 0 clipped to a floor below the smallest).
    ts, res = per_update(traj, "residual")
    pos = [v for v in res if v > 0 and math.isfinite(v)]
    floor = min(pos) / 10 if pos else 1e-12
    axes[6].plot(ts, [floor if v <= 0 else v for v in res], color="C3", lw=0.8)
    axes[6].set_yscale("log")
    axes[6].set_ylabel("residual")
    axes[6].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, lw=0.4, alpha=0.5)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def closest_approach(drone, obs):
    """(drone row, obstacle row) of the smallest 3-D distance at the update times both have."""
    at = {round(t, 6): j for j, t in enumerate(obs["t"])}
    best, best_dist = None, math.inf
    for k, t in enumerate(drone["t"]):
        j = at.get(round(t, 6))
        if j is not None:
            dist = math.dist((drone["x"][k], drone["y"][k], drone["z"][k]),
                             (obs["x"][j], obs["y"][j], obs["z"][j]))
            if dist < best_dist:
                best, best_dist = (k, j), dist
    return best


def draw_obstacles(ax, traj, obstacles, keep):
    """Obstacle paths and keep-out circles at each drone's closest approach; legend entries."""
    drawn, moving = [], False  # drawn: circle centres (a static obstacle: one circle for all)
    for j, o in sorted(obstacles.items()):
        r = keep[j] if j < len(keep) else DEFAULT_KEEP_OUT_M
        ax.plot(o["x"], o["y"], color="0.25", lw=1.0, zorder=2)
        ax.plot(o["x"][0], o["y"][0], "+", color="0.25", ms=10, mew=1.5, zorder=2)
        if math.dist((o["x"][0], o["y"][0]), (o["x"][-1], o["y"][-1])) > 1e-6:
            moving = True
            for k in (0, -1):
                ax.add_patch(Circle((o["x"][k], o["y"][k]), r, **KEEP_OUT_FAINT))
        for d in traj.values():
            ca = closest_approach(d, o)
            if ca is None:
                continue
            centre = (o["x"][ca[1]], o["y"][ca[1]])
            ax.plot([d["x"][ca[0]], centre[0]], [d["y"][ca[0]], centre[1]], color="tab:red",
                    lw=0.8, ls="--", zorder=2)
            if all(math.dist(centre, c) > 1e-6 for c in drawn):
                drawn.append(centre)
                ax.add_patch(Circle(centre, r, **KEEP_OUT))
    radii = "/".join(f"{r:g}" for r in keep) + " m" if keep else f"{DEFAULT_KEEP_OUT_M:g} m (default)"
    handles = [Line2D([], [], color="0.25", marker="+", ms=10, mew=1.5), Circle((0, 0), 1, **KEEP_OUT),
               Line2D([], [], color="tab:red", lw=0.8, ls="--")]
    labels = ["obstacle path (+ start)", f"keep-out {radii}\nat closest approach", "closest approach"]
    if moving:
        handles.append(Line2D([], [], color="tab:red", lw=0.8, ls=":", alpha=0.45))
        labels.append("keep-out at start / end")
    return handles, labels


def plot_xy(path, traj, summary, obstacles=None, occupied=None):
    ids = sorted(traj)
    colors = drone_colors(len(ids))
    fig, ax = plt.subplots(figsize=(9, 7), constrained_layout=True)
    handles, labels = [], []
    if occupied:
        # Occupied voxels of the map at the altitudes flown (map_slice.csv), drawn first.
        ax.scatter(occupied["x"], occupied["y"], s=2, marker="s", color="0.35", lw=0, zorder=1)
        handles.append(Line2D([], [], marker="s", color="0.35", ls="none", ms=5))
        labels.append("occupied (flight altitudes)")
    for i, c in zip(ids, colors):
        d = traj[i]
        ax.plot(d["x"], d["y"], color=c, lw=1.2, zorder=3)
        ax.plot(d["x"][0], d["y"][0], "o", color=c, mec="k", ms=7, zorder=4)
        ax.plot(d["x"][-1], d["y"][-1], "s", color=c, mec="k", ms=7, zorder=4)
        tx = summary["targets"].get(i) or sorted(set(zip(d["ref_x"], d["ref_y"])))[:50]
        ax.plot([p[0] for p in tx], [p[1] for p in tx], "x", color=c, ms=9, mew=2, zorder=4)
        if 1 < len(ids) <= MAX_LEGEND_DRONES:
            handles.append(Line2D([], [], color=c, lw=1.2))
            labels.append(f"drone {i}")
    gray = dict(color="0.5", ls="none", ms=7)
    handles += [Line2D([], [], marker="o", mec="k", **gray),
                Line2D([], [], marker="s", mec="k", **gray), Line2D([], [], marker="x", mew=2, **gray)]
    labels += ["start", "end", "target"]

    title = f"{summary['scenario']}: xy path" + ("s" if len(ids) > 1 else "")
    if obstacles:
        h, lab = draw_obstacles(ax, traj, obstacles, summary["keep_out"])
        handles, labels = handles + h, labels + lab
        # Minimum obstacle distance from summary.json (over the 1 ms plant instants).
        dists = {i: v for i, v in summary["min_dist"].items() if v is not None}
        if len(dists) > 3:
            i = min(dists, key=dists.get)
            title += f"\nmin obstacle distance {dists[i]:.3f} m (drone {i})"
        elif dists:
            title += "\nmin obstacle distance " + ", ".join(
                f"drone {i}: {v:.3f} m" for i, v in sorted(dists.items()))
    maps = {i: v for i, v in summary.get("min_map", {}).items() if v is not None}
    if occupied and maps:
        i = min(maps, key=maps.get)
        title += f"\nmin map distance {maps[i]:.3f} m (drone {i}, 1 ms samples)"
    ax.set_title(title)
    if len(ids) > MAX_LEGEND_DRONES:
        drone_colorbar(fig, ax, ids, colors, location="bottom")  # the legend is on the right
    ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1), fontsize=8,
              borderaxespad=0)
    ax.set_aspect("equal", adjustable="datalim")
    ax.margins(0.08)
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_separation(path, sep, traj, summary_path):
    with open(summary_path) as f:
        raw = json.load(f)
    keep = raw.get("keep_out_m")
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True, constrained_layout=True)
    ax1.plot(sep["t"], sep["min_separation_m"], color="C0", lw=1.2, label="closest pair (1 ms samples)")
    if keep is not None:
        ax1.axhline(keep, color="C3", ls="--", lw=1.2, label=f"d_des = {keep:g} m")
    title = f"{raw.get('scenario', '')}: separation"
    if raw.get("min_separation_m") is not None:
        a, b, t = raw["closest_pair"]
        title += f" (min {raw['min_separation_m']:.3f} m, drones {a} and {b} at {t:.2f} s)"
    ax1.set_title(title)
    ax1.set_ylabel("min pair distance [m]")
    ax1.set_ylim(bottom=0)
    ax1.grid(True, lw=0.4, alpha=0.5)
    ax1.legend(loc="upper right", fontsize=8)
    t, us = per_update(traj, "solve_us")
    ax2.plot(t, us, color="C2", lw=1.0)
    ax2.set_yscale("log")
    ax2.set_ylabel("solve time [us]")
    ax2.set_xlabel("t [s]")
    ax2.grid(True, which="both", lw=0.4, alpha=0.5)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv):
    if len(argv) != 2:
        print("usage: plot_run.py DIR", file=sys.stderr)
        return 2
    out = argv[1]
    try:
        if not os.path.isdir(out):
            raise InputError(f"{out}: not a directory")
        traj = read_csv(os.path.join(out, "trajectory.csv"), TRAJ_COLS, "drone")
        summary = load_summary(os.path.join(out, "summary.json"))
        obs_path = os.path.join(out, "obstacles.csv")
        obstacles = read_csv(obs_path, OBS_COLS, "obstacle") if os.path.exists(obs_path) else None
    except InputError as e:
        print(f"plot_run.py: {e}", file=sys.stderr)
        return 1

    jobs = [("trajectory.png", lambda p: plot_trajectory(p, traj, summary))]
    slice_path = os.path.join(out, "map_slice.csv")
    occupied = None
    if os.path.exists(slice_path):
        try:
            occupied = read_csv(slice_path, ["x", "y"], None)[0]
        except InputError as e:
            print(f"plot_run.py: {e}", file=sys.stderr)
            return 1
    if obstacles or occupied:
        jobs.append(("xy_path.png", lambda p: plot_xy(p, traj, summary, obstacles, occupied)))
    if len(traj) > 1:
        jobs.append(("xy_paths.png", lambda p: plot_xy(p, traj, summary)))
    sep_path = os.path.join(out, "separation.csv")
    if os.path.exists(sep_path):
        try:
            sep = read_csv(sep_path, SEP_COLS, None)[0]
        except InputError as e:
            print(f"plot_run.py: {e}", file=sys.stderr)
            return 1
        jobs.append(("separation.png",
                     lambda p: plot_separation(p, sep, traj, os.path.join(out, "summary.json"))))
    for name, plot in jobs:
        plot(os.path.join(out, name))
        print(f"wrote {os.path.join(out, name)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
