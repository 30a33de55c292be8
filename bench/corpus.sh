#!/usr/bin/env bash
# Foreign-problem benchmark: the seeded corpus (100 random mpQPs and the
# unstable plants, tests/src/corpus.rs) built by `mpcgen build`, each law
# verified by `mpcgen verify` (500 points unless VERIFY_SAMPLES says), and
# the same condensed mpQPs solved by PPOPT (solve only, no search tree),
# side by side in one run.
# Prints one Markdown row per problem, then the summary of BENCHMARKS.md
# ("Foreign problems").
# Usage: bench/corpus.sh [COUNT]   (default 100 random problems)
# Env: BUILD_LIMIT (seconds per mpcgen build, default 20),
#      VERIFY_SAMPLES (points per verify, default 500),
#      PPOPT_TIMEOUT (seconds per PPOPT run, default 60),
#      PPOPT_ALGORITHM (default combinatorial), SKIP_PPOPT=1 to skip it.
# PPOPT is installed into bench/.venv from PyPI on first use.
set -eu
cd "$(dirname "$0")/.."
count=${1:-100}
build_limit=${BUILD_LIMIT:-20}
samples=${VERIFY_SAMPLES:-500}
ppopt_timeout=${PPOPT_TIMEOUT:-60}
algorithm=${PPOPT_ALGORITHM:-combinatorial}
venv=bench/.venv
if [ -z "${SKIP_PPOPT:-}" ] && [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q ppopt numpy
fi
cargo build --release -q -p mpcgen -p conformance
mpcgen=./target/release/mpcgen
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
./target/release/write_corpus "$tmp/specs" "$count"
json() { python3 -c "import json,sys; d=json.load(open('$1')); print($2)"; }

built=0; verified=0; refused=0; infeasible=0; other=0; ppopt_solved=0; total=0
: > "$tmp/times_build"; : > "$tmp/times_ppopt"
echo "| problem | n_θ | n_z | rows | mpcgen | regions | build s | verify ($samples pts) | PPOPT | PPOPT regions | PPOPT s |"
echo "| --- | ---: | ---: | ---: | --- | ---: | ---: | --- | --- | ---: | ---: |"
for spec in "$tmp"/specs/*.json; do
  name=$(basename "$spec" .json)
  total=$((total + 1))
  dims=$(python3 -c "
import json; d=json.load(open('$spec'))
m=d.get('mpqp')
print('%d %d %d' % ((len(m['f'][0]), len(m['h']), len(m['g'])) if m else (len(d['region']['x_min']), 0, 0)))")
  read -r nt nz rows <<< "$dims"
  start=$EPOCHREALTIME
  set +e
  timeout "$((build_limit + 5))" "$mpcgen" build "$spec" --out-dir "$tmp/out" --quiet \
    --time-limit "$build_limit" > "$tmp/build.out" 2> "$tmp/build.err"
  rc=$?
  set -e
  end=$EPOCHREALTIME
  t=$(echo "$end - $start" | bc)
  regions="-"; verdict="-"
  case $rc in
    0)
      built=$((built + 1)); outcome="built"
      echo "$t" >> "$tmp/times_build"
      regions=$(sed -n 's/^[^:]*: \([0-9]*\) regions.*/\1/p' "$tmp/build.out")
      if "$mpcgen" verify "$spec" --law "$tmp/out/$name.law.json" --samples "$samples" --quiet > "$tmp/verify.out" 2>&1; then
        verified=$((verified + 1)); verdict="pass"
      else
        verdict="FAIL"
      fi ;;
    2)
      if grep -q "infeasible for every\|without interior" "$tmp/build.err"; then
        infeasible=$((infeasible + 1)); outcome="refused: infeasible"
      else
        other=$((other + 1)); outcome="exit 2"
      fi ;;
    1) refused=$((refused + 1)); outcome="refused: check" ;;
    3) refused=$((refused + 1)); outcome="stopped: $(grep -o 'time limit\|region limit\|numerical' "$tmp/build.err" | head -1)" ;;
    *) other=$((other + 1)); outcome="exit $rc" ;;
  esac
  p_out="-"; p_regions="-"; p_t="-"
  if [ -z "${SKIP_PPOPT:-}" ]; then
    "$mpcgen" export-mpqp "$spec" > "$tmp/mpqp.json" 2>/dev/null || true
    set +e
    timeout "$ppopt_timeout" "$venv/bin/python" bench/ppopt_solve.py "$tmp/mpqp.json" "$algorithm" \
      > "$tmp/ppopt.json" 2>/dev/null
    prc=$?
    set -e
    # PPOPT may print warnings first: its answer is the last line.
    tail -n 1 "$tmp/ppopt.json" > "$tmp/ppopt.last" 2>/dev/null || true
    if [ $prc = 0 ] && p_regions=$(json "$tmp/ppopt.last" 'd["regions"]' 2>/dev/null); then
      ppopt_solved=$((ppopt_solved + 1)); p_out="solved"
      p_t=$(json "$tmp/ppopt.last" '"%.3f" % d["seconds"]')
      echo "$p_t" >> "$tmp/times_ppopt"
    elif [ $prc = 124 ]; then p_out="timeout"; else p_out="error"; fi
  fi
  printf '| %s | %s | %s | %s | %s | %s | %.3f | %s | %s | %s | %s |\n' \
    "$name" "$nt" "$nz" "$rows" "$outcome" "$regions" "$t" "$verdict" "$p_out" "$p_regions" "$p_t"
done
median() { sort -g "$1" | awk '{a[NR]=$1} END {if (NR) printf "%.3f\n", a[int((NR+1)/2)]; else print "-"}'; }
echo
echo "| of $total | built and verified | refused infeasible / no interior | stopped or refused by the check | other | median build s | PPOPT solved (${ppopt_timeout} s) | PPOPT median s |"
echo "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
echo "| mpcgen ($(date -u +%Y-%m-%d)) | $verified of $built built | $infeasible | $refused | $other | $(median "$tmp/times_build") | $ppopt_solved | $(median "$tmp/times_ppopt") |"
