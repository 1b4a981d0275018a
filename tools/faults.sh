#!/usr/bin/env bash
# The fault suite (test/test_faults.cpp): every fault on both fleets (swap4, circle8), a real-time
# flight each, one after the other, and a table of what was measured: fault, fleet, expected
# reaction, measured reaction time, min separation (any pair, true positions), min separation to
# the faulted drone, max state age of a tracking command, verdict.
#   tools/faults.sh [--repeat N] [--filter PATTERN] [--fleet swap4|circle8] [--ci] [--md FILE]
# --filter: a test name or part of one (SimKill9, ServeSigstop5s, 'DroneLinkCut/swap4') or a
# GoogleTest filter with '*'; --ci: only the subset CI runs (the test file's header); --md: also
# write the table as Markdown (docs/faults.md takes it). BUILD=dir: another build directory.
# Each flight takes 14-22 s; the whole suite once, about 9 minutes. Exit code 1 if a row FAILs.
# The link-cut test needs root (ip netns); without it, it is skipped.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${BUILD:-build}"
repeat=1
filter=""
fleet=""
ci=0
md=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --repeat) repeat="$2"; shift 2 ;;
    --filter) filter="$2"; shift 2 ;;
    --fleet) fleet="$2"; shift 2 ;;
    --ci) ci=1; shift ;;
    --md) md="$2"; shift 2 ;;
    -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
    *) echo "faults.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[[ "$repeat" =~ ^[1-9][0-9]*$ ]] || { echo "faults.sh: --repeat: a positive count" >&2; exit 2; }

cd "$root"
if [[ -f "$build/CMakeCache.txt" ]]; then
  cmake --build "$build" -j"$(nproc)" --target fleetmpc fleetmpc_fault_tests >/dev/null
else
  tools/ensure_built.sh "$build" >/dev/null
  cmake --build "$build" -j"$(nproc)" --target fleetmpc_fault_tests >/dev/null
fi
bin="$root/$build/test/fleetmpc_fault_tests"

gfilter="*"
if [[ -n "$filter" ]]; then
  if [[ "$filter" == *"*"* ]]; then gfilter="$filter"; else gfilter="*${filter}*"; fi
fi
[[ -n "$fleet" ]] && gfilter="${gfilter%\*}*/${fleet}"

export CYCLONEDDS_URI="file://$root/config/cyclonedds-loopback.xml"
[[ "$ci" == 1 ]] || export FLEETMPC_FAULTS_ALL=1
log="$(mktemp /tmp/fleetmpc_faults.XXXXXX.log)"
for ((r = 1; r <= repeat; ++r)); do
  echo "faults.sh: run $r of $repeat (filter $gfilter), log $log" >&2
  "$bin" --gtest_filter="$gfilter" 2>&1 | sed -u "s/^FAULTROW /FAULTROW run=$r /" | tee -a "$log" |
    grep --line-buffered -E '^\[ +(RUN|OK|FAILED|SKIPPED) +\] [^ ]|^FAULTROW' >&2 || true
done

python3 - "$log" "$repeat" "$md" <<'EOF'
import sys
log, repeat, md = sys.argv[1], int(sys.argv[2]), sys.argv[3]
rows = []
for line in open(log):
    if line.startswith("FAULTROW "):
        rows.append(dict(kv.split("=", 1) for kv in line.split()[1:]))
cols = [("fault", "fault"), ("fleet", "fleet"), ("expected", "expected reaction"),
        ("reaction_s", "reaction [s]"), ("min_sep", "min sep [m]"),
        ("min_sep_faulted", "min sep to faulted [m]"), ("max_age", "max tracking state age [s]"),
        ("verdict", "verdict")]
if repeat > 1:
    cols.insert(2, ("run", "run"))
table = [[r.get(k, "-") for k, _ in cols] for r in rows]
heads = [h for _, h in cols]
w = [max(len(h), *(len(t[i]) for t in table)) if table else len(h) for i, h in enumerate(heads)]
print()
print("  ".join(h.ljust(w[i]) for i, h in enumerate(heads)))
for t in table:
    print("  ".join(c.ljust(w[i]) for i, c in enumerate(t)))
if repeat > 1 and rows:
    # Per fault and fleet: the worst of the runs.
    print("\nworst of %d runs:" % repeat)
    groups = {}
    for r in rows:
        groups.setdefault((r["fault"], r["fleet"]), []).append(r)
    def num(v):
        try:
            return float(v)
        except ValueError:
            return None
    for (fault, fleet), rs in groups.items():
        seps = [num(r["min_sep"]) for r in rs if num(r["min_sep"]) is not None]
        ages = [num(r["max_age"]) for r in rs if num(r["max_age"]) is not None]
        npass = sum(r["verdict"] == "PASS" for r in rs)
        print("  %-24s %-8s min sep %s m, max age %s s, %d/%d PASS" % (
            fault, fleet, "%.3f" % min(seps) if seps else "-",
            "%.3f" % max(ages) if ages else "-", npass, len(rs)))
if md:
    with open(md, "w") as f:
        f.write("| " + " | ".join(heads) + " |\n")
        f.write("|" + "|".join("---" for _ in heads) + "|\n")
        for t in table:
            f.write("| " + " | ".join(t) + " |\n")
sys.exit(1 if any(r["verdict"] != "PASS" for r in rows) else 0)
EOF
