#!/usr/bin/env bash
# Trust on problems nobody tuned for: the seeded random MPC problems
# (tests/src/corpus.rs, `random_mpc`) of seeds FIRST..LAST, each in f64 (as
# generated) and in f32, through `mpcgen build` and `mpcgen verify --law`
# (2,000 seeded points against the online QP). One line per build:
#   NAME FLOAT build=EXIT verify=EXIT REGIONS seconds
# then `N passed, N failed`; exit 1 when any build or verification failed.
# A build stopped by its time limit (exit 3: `--time-limit`, default 600 s)
# counts as failed too: it names a problem the tool cannot yet do.
# Usage: scripts/random-mpc-campaign.sh [FIRST [LAST]]   (default 0 149)
# Env: SCALED=1 takes the same seeds in badly chosen units instead
#      (`badly_scaled_mpc`: each state rescaled by up to 10^±4).
# Env: TIME_LIMIT (seconds per build, default 600), KEEP=DIR keeps the
#      specs, laws and logs there (default: a temporary directory).
set -u
cd "$(dirname "$0")/.."
first=${1:-0}
last=${2:-149}
limit=${TIME_LIMIT:-600}
cargo build --release -q -p mpcgen -p conformance || exit 2
root=$PWD
if [ -n "${KEEP:-}" ]; then
  work=$KEEP
  mkdir -p "$work"
else
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
fi
mkdir -p "$work/specs" "$work/out"
if [ -n "${SCALED:-}" ]; then
  family=scaled_mpc
  "$root/target/release/write_corpus" "$work/specs" 0 0 $((last + 1)) > /dev/null || exit 2
else
  family=rand_mpc
  "$root/target/release/write_corpus" "$work/specs" 0 $((last + 1)) > /dev/null || exit 2
fi
passed=0
failed=0
for seed in $(seq "$first" "$last"); do
  base=$work/specs/${family}_$seed.json
  for float in f64 f32; do
    spec=$work/specs/${family}_${seed}_$float.json
    python3 -c "
import json, sys
d = json.load(open(sys.argv[1]))
d['codegen']['float'] = sys.argv[2]
d['name'] = sys.argv[3]
json.dump(d, open(sys.argv[4], 'w'), indent=1)" "$base" "$float" "${family}_${seed}_$float" "$spec"
    name=${family}_${seed}_$float
    start=$(date +%s.%N)
    "$root/target/release/mpcgen" build -q --time-limit "$limit" --out-dir "$work/out" "$spec" \
      > "$work/out/$name.build.log" 2>&1
    build=$?
    verify=-
    if [ $build = 0 ]; then
      "$root/target/release/mpcgen" verify -q --samples 2000 --law "$work/out/$name.law.json" "$spec" \
        > "$work/out/$name.verify.log" 2>&1
      verify=$?
    fi
    seconds=$(python3 -c "import sys; print(f'{float(sys.argv[2]) - float(sys.argv[1]):.1f}')" "$start" "$(date +%s.%N)")
    regions=$(grep -o '^[a-z0-9_]*: [0-9]* regions' "$work/out/$name.build.log" | grep -o '[0-9]* regions' || echo '- regions')
    echo "$name $float build=$build verify=$verify $regions ${seconds}s"
    if [ $build = 0 ] && [ "$verify" = 0 ]; then
      passed=$((passed + 1))
    else
      failed=$((failed + 1))
      head -c 600 "$work/out/$name.build.log"
      [ -f "$work/out/$name.verify.log" ] && tail -5 "$work/out/$name.verify.log"
    fi
    # The tables of the largest problems are hundreds of MB: keep the logs only.
    [ -z "${KEEP:-}" ] && rm -f "$work/out/$name.rs" "$work/out/$name.law.json"
  done
done
echo "$passed passed, $failed failed"
[ $failed = 0 ]
