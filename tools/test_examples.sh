#!/usr/bin/env bash
# The installed package as a new user sees it: installs the build tree (default build/, or $1)
# into a temporary prefix, checks that nothing installed refers to the source or build tree,
# configures examples/ against the prefix with the compiler's default flags (no -march), builds
# and runs the examples with their results asserted, and the ABI check: a program compiled with
# default flags (and one with the libraries' -march) runs config/paper_square.yaml through the
# public API; its trajectory must be the installed `fleetmpc run`'s, bit for bit.
set -euo pipefail
cd "$(dirname "$0")/.."
src=$(pwd)
build=$(cd "${1:-build}" && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
prefix=$tmp/prefix
fail() { echo "[examples] FAIL: $*" >&2; exit 1; }

echo "[examples] install $build into a temporary prefix"
cmake --install "$build" --prefix "$prefix" > /dev/null
for f in include/fleetmpc/core/types.hpp include/fleetmpc/version.hpp lib/cmake/fleetmpc/fleetmpcConfig.cmake \
  lib/cmake/fleetmpc/fleetmpcConfigVersion.cmake share/fleetmpc/config/paper_square.yaml \
  share/fleetmpc/plot_run.py; do
  [ -e "$prefix/$f" ] || fail "not installed: $f"
done
[ ! -e "$prefix/include/fleetmpc/core/batch_math.hpp" ] || fail "a private header was installed"
if grep -rlF -e "$src" -e "$build" "$prefix/include" "$prefix/lib/cmake" "$prefix/share"; then
  fail "installed files above refer to the source or build tree"
fi
cli=$prefix/bin/fleetmpc
"$cli" --version | grep -q "^fleetmpc [0-9]" || fail "fleetmpc --version"

echo "[examples] configure examples/ against it (default compiler flags) and build"
# No CXXFLAGS from the environment: the compiler's defaults, whatever the libraries used.
env -u CXXFLAGS -u CFLAGS cmake -S examples -B "$tmp/build" -DCMAKE_PREFIX_PATH="$prefix" \
  -DCMAKE_BUILD_TYPE=Release > "$tmp/configure.log" || { cat "$tmp/configure.log"; fail "configure"; }
grep -q -- "-march" "$tmp/build/CMakeFiles/abi_check.dir/flags.make" && fail "abi_check built with -march"
cmake --build "$tmp/build" -j"$(nproc)" > "$tmp/build.log" || { cat "$tmp/build.log"; fail "build"; }

echo "[examples] paper_square"
out=$("$tmp/build/paper_square") || { echo "$out"; fail "paper_square"; }
echo "  $out"
err=$(sed -n 's/.*final position error \([0-9.]*\) m.*/\1/p' <<< "$out")
awk -v e="$err" 'BEGIN { exit !(e != "" && e < 0.05) }' || fail "paper_square: final error $err m, not < 0.05 m"

echo "[examples] fleet_from_code"
out=$("$tmp/build/fleet_from_code") || { echo "$out"; fail "fleet_from_code"; }
sed 's/^/  /' <<< "$out"
grep -q "4 of 4 arrived" <<< "$out" || fail "fleet_from_code: not all arrived"
sep=$(sed -n 's/.*min separation \([0-9.]*\) m.*/\1/p' <<< "$out")
awk -v s="$sep" 'BEGIN { exit !(s != "" && s > 0.5) }' || fail "fleet_from_code: min separation $sep m"

echo "[examples] ABI: paper_square through the public API vs the installed fleetmpc run"
scenario=$prefix/share/fleetmpc/config/paper_square.yaml
"$cli" run "$scenario" --out "$tmp/cli" --quiet > "$tmp/cli.log" 2> "$tmp/cli.err" || { cat "$tmp/cli.err"; fail "fleetmpc run"; }
grep -q "plots skipped: the plot script" "$tmp/cli.err" && fail "the installed fleetmpc did not find share/fleetmpc/plot_run.py"
# trajectory.csv without its solve-time column (wall clock): the rest is the run.
strip() { python3 -c '
import csv, sys
rows = list(csv.reader(open(sys.argv[1])))
drop = [i for i, h in enumerate(rows[0]) if "solve_us" in h or h.endswith("_us")]
for r in rows: print(",".join(v for i, v in enumerate(r) if i not in drop))' "$1"; }
strip "$tmp/cli/trajectory.csv" > "$tmp/cli.csv"
for app in abi_check abi_check_march; do
  [ -x "$tmp/build/$app" ] || continue
  "$tmp/build/$app" "$scenario" "$tmp/$app" > "$tmp/$app.txt" || fail "$app"
  strip "$tmp/$app/trajectory.csv" > "$tmp/$app.csv"
  cmp -s "$tmp/cli.csv" "$tmp/$app.csv" || { diff "$tmp/cli.csv" "$tmp/$app.csv" | head; fail "$app: trajectory differs from fleetmpc run"; }
  sed 's/^/  /' "$tmp/$app.txt" | head -3
done
if [ -e "$tmp/abi_check_march.txt" ]; then
  # The layout seen by the default-flags program and by the -march one, and the trajectory bits
  # each read through its own view of the types: the same.
  cmp -s <(head -3 "$tmp/abi_check.txt") <(head -3 "$tmp/abi_check_march.txt") ||
    { diff "$tmp/abi_check.txt" "$tmp/abi_check_march.txt"; fail "layout or trajectory differs with -march"; }
fi
echo "  trajectory.csv identical to fleetmpc run's (default flags$([ -e "$tmp/abi_check_march.txt" ] && echo ' and -march'))"

if [ -x "$tmp/build/minimal_driver" ]; then
  echo "[examples] minimal_driver against the installed fleetmpc serve"
  export CYCLONEDDS_URI=file://$prefix/share/fleetmpc/config/cyclonedds-loopback.xml
  domain=$((100 + RANDOM % 100))
  "$cli" serve --config "$prefix/share/fleetmpc/config/fleet_paper_square.yaml" --domain "$domain" \
    --duration 4 > "$tmp/serve.log" 2>&1 &
  serve=$!
  out=$("$tmp/build/minimal_driver" 0 "$domain" 3) || fail "minimal_driver"
  wait "$serve" || { cat "$tmp/serve.log"; fail "fleetmpc serve"; }
  echo "  $out"
  taken=$(sed -n 's/.*published, \([0-9]*\) commands taken.*/\1/p' <<< "$out")
  [ "${taken:-0}" -gt 0 ] || { cat "$tmp/serve.log"; fail "minimal_driver received no command"; }
fi
echo "[examples] all passed"
