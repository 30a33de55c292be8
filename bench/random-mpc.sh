#!/usr/bin/env bash
# Host speed on problems nobody tuned for: the seeded random MPC problems
# (tests/src/corpus.rs, `random_mpc`) regenerated into a scratch copy of
# the committed tree beside the shipped specs, then the `control` bench
# there (criterion's own timings skipped; its per-state summary kept).
# Prints the bench's `summary` lines (the shipped modules' too, as this
# run's yardstick). Numbers go in BENCHMARKS.md ("Random MPC problems").
# Usage: bench/random-mpc.sh [COUNT]   (default 18: seeds 0..COUNT)
# Env: TABLE_BYTES sets `codegen.table_bytes` of every random spec
#      (default: none, the tool's default budget); TREE_EFFORT sets
#      `codegen.tree_effort` (default: none, 1).
set -eu
cd "$(dirname "$0")/.."
count=${1:-18}
cargo build --release -q -p mpcgen -p conformance
root=$PWD
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir "$tmp/repo"
git archive HEAD | tar -x -C "$tmp/repo"
"$root/target/release/write_corpus" "$tmp/specs" 0 "$count"
for spec in "$tmp"/specs/rand_mpc_*.json; do
  python3 -c "
import json, sys
d = json.load(open(sys.argv[1]))
for key, value in (('table_bytes', sys.argv[2]), ('tree_effort', sys.argv[3])):
    if value:
        d['codegen'][key] = int(value)
json.dump(d, open(sys.argv[1], 'w'), indent=1)" "$spec" "${TABLE_BYTES:-}" "${TREE_EFFORT:-}"
  cp "$spec" "$tmp/repo/specs/"
done
cd "$tmp/repo"
"$root/target/release/mpcgen" regen --quiet
CARGO_TARGET_DIR="$root/target/random-mpc" \
  cargo bench -q -p conformance --features bench --bench control -- '^$' 2>/dev/null |
  grep '^summary'
