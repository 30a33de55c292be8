#!/usr/bin/env bash
# Solver benchmark: `mpcgen build` and `mpcgen solve` against PPOPT on the
# same condensed mpQPs, side by side in one run. Prints the Markdown table of
# BENCHMARKS.md ("Solver") and then the thread table.
# Usage: bench/run.sh [SPEC...]   (default: the shipped MPC specs)
# Env: PPOPT_ALGORITHMS (default "combinatorial graph geometric"),
#      PPOPT_TIMEOUT (seconds per PPOPT run, default 900), REPEATS (default 3),
#      BUILD_REPEATS (runs of `mpcgen build` per spec, default 20).
# PPOPT is installed into bench/.venv from PyPI on first use.
set -eu
cd "$(dirname "$0")/.."
venv=bench/.venv
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q ppopt numpy
fi
cargo build --release -q -p mpcgen
specs=("$@")
[ ${#specs[@]} -gt 0 ] || specs=(specs/double_integrator.json specs/coupled_masses.json specs/unicycle_paper.json)
algorithms=${PPOPT_ALGORITHMS:-"combinatorial graph geometric"}
repeats=${REPEATS:-3}
# A build takes milliseconds: more runs for its best (the machine's noise is
# of the same order).
build_repeats=${BUILD_REPEATS:-20}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mpcgen=./target/release/mpcgen

# Best wall-clock seconds of $2 runs of the command after it. The clock is
# bash's $EPOCHREALTIME (no process of its own: `$(date)` around the command
# would add its fork and exec, about a millisecond, to every time).
best_of_n() {
  local n=$1 best=""
  shift
  for _ in $(seq "$n"); do
    local start end t
    start=$EPOCHREALTIME
    "$@" > "$tmp/out" 2>/dev/null
    end=$EPOCHREALTIME
    t=$(echo "$end - $start" | bc)
    if [ -z "$best" ] || [ "$(echo "$t < $best" | bc)" = 1 ]; then best=$t; fi
  done
  echo "$best"
}
best_of() { best_of_n "$repeats" "$@"; }
json() { python3 -c "import json,sys; d=json.load(open('$1')); print($2)"; }

echo "| problem | regions (mpcgen / PPOPT) | LPs/region | QPs | mpcgen solve s | mpcgen build s | $(for a in $algorithms; do printf 'PPOPT %s s | ' "$a"; done)solve vs best PPOPT | build vs best PPOPT |"
echo "| --- | --- | ---: | ---: | ---: | ---: | $(for a in $algorithms; do printf -- '---: | '; done)---: | ---: |"
for spec in "${specs[@]}"; do
  name=$(basename "$spec" .json)
  build=$(best_of_n "$build_repeats" "$mpcgen" build "$spec" --out-dir "$tmp" --quiet)
  solve_best=""
  for _ in $(seq "$repeats"); do
    "$mpcgen" solve "$spec" --quiet > "$tmp/solve.json"
    s=$(json "$tmp/solve.json" 'd["stats"]["seconds"]')
    if [ -z "$solve_best" ] || [ "$(echo "$s < $solve_best" | bc)" = 1 ]; then solve_best=$s; fi
  done
  regions=$(json "$tmp/solve.json" 'd["regions"]')
  lpr=$(json "$tmp/solve.json" '"%.3f" % (d["stats"]["lps"] / max(d["regions"], 1))')
  qps=$(json "$tmp/solve.json" 'd["stats"]["qps"]')
  "$mpcgen" export-mpqp "$spec" > "$tmp/$name.mpqp.json"
  cells="" best_ppopt="" pregions="-"
  for alg in $algorithms; do
    res=$(timeout "${PPOPT_TIMEOUT:-900}" "$venv/bin/python" bench/ppopt_solve.py "$tmp/$name.mpqp.json" "$alg" 2>/dev/null | tail -n 1 || true)
    [ -n "$res" ] || res='{"seconds": null, "regions": null}'
    psec=$(echo "$res" | python3 -c 'import json,sys; d=json.load(sys.stdin); print("timeout" if d["seconds"] is None else "%.3f" % d["seconds"])')
    preg=$(echo "$res" | python3 -c 'import json,sys; d=json.load(sys.stdin); print("-" if d["regions"] is None else d["regions"])')
    cells="$cells$psec | "
    if [ "$psec" != timeout ]; then
      pregions=$preg
      if [ -z "$best_ppopt" ] || [ "$(echo "$psec < $best_ppopt" | bc)" = 1 ]; then best_ppopt=$psec; fi
    fi
  done
  ratio() { python3 -c "print('-' if '$best_ppopt' == '' else '%.0f×' % (float('$best_ppopt') / max(float('$1'), 1e-9)))"; }
  printf '| %s | %s / %s | %s | %s | %.4f | %.4f | %s%s | %s |\n' "$name" "$regions" "$pregions" "$lpr" "$qps" "$solve_best" "$build" "$cells" "$(ratio "$solve_best")" "$(ratio "$build")"
done

echo
echo "| problem | regions | 1 thread s | 2 threads s | speed-up |"
echo "| --- | ---: | ---: | ---: | ---: |"
for spec in "${specs[@]}"; do
  name=$(basename "$spec" .json)
  t1=$(best_of "$mpcgen" solve "$spec" --quiet --threads 1)
  t2=$(best_of "$mpcgen" solve "$spec" --quiet --threads 2)
  regions=$(json "$tmp/out" 'd["regions"]')
  printf '| %s | %s | %.4f | %.4f | %.2f× |\n' "$name" "$regions" "$t1" "$t2" "$(echo "$t1 / $t2" | bc -l)"
done
