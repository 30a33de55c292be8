#!/usr/bin/env bash
# Solver benchmark: `mpcgen build` against PPOPT on the same condensed mpQPs,
# side by side in one run. Prints a Markdown table for BENCHMARKS.md.
# Usage: bench/run.sh [SPEC...]   (default: the shipped MPC specs)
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
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "| problem | mpcgen regions | mpcgen solve s | mpcgen build s (wall) | LPs/region | PPOPT algorithm | PPOPT regions | PPOPT s | ratio |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"
for spec in "${specs[@]}"; do
  name=$(basename "$spec" .json)
  start=$(date +%s.%N)
  line=$(./target/release/mpcgen build "$spec" --out-dir "$tmp" --quiet)
  end=$(date +%s.%N)
  wall=$(echo "$end - $start" | bc)
  regions=$(echo "$line" | sed -E 's/.*: ([0-9]+) regions.*/\1/')
  solve=$(echo "$line" | sed -E 's/.* ([0-9.]+) s \(.*/\1/')
  lpr=$(echo "$line" | sed -E 's/.* ([0-9.]+) LPs\/region.*/\1/')
  ./target/release/mpcgen export-mpqp "$spec" > "$tmp/$name.mpqp.json"
  for alg in $algorithms; do
    res=$(timeout "${PPOPT_TIMEOUT:-900}" "$venv/bin/python" bench/ppopt_solve.py "$tmp/$name.mpqp.json" "$alg" 2>/dev/null | tail -n 1 || echo '{"seconds": null, "regions": null}')
    [ -n "$res" ] || res='{"seconds": null, "regions": null}'
    psec=$(echo "$res" | python3 -c 'import json,sys; d=json.load(sys.stdin); print("timeout" if d["seconds"] is None else "%.3f" % d["seconds"])')
    preg=$(echo "$res" | python3 -c 'import json,sys; d=json.load(sys.stdin); print("-" if d["regions"] is None else d["regions"])')
    ratio=$(python3 -c "print('-' if '$psec' == 'timeout' else '%.0f×' % (float('$psec') / max(float('$wall'), 1e-9)))")
    echo "| $name | $regions | $solve | $wall | $lpr | $alg | $preg | $psec | $ratio |"
  done
done
