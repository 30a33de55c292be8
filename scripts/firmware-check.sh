#!/usr/bin/env bash
# Builds firmware/ for a Cortex-M4F (thumbv7em-none-eabihf), runs it under
# QEMU (mps2-an386) and checks it against its host twin:
#
#   * every generated module answers bit for bit as on the host over the
#     same deterministic states (firmware/src/lib.rs): sampled states of
#     its box, then a state on every walk of its tree from the root
#     (`mpcgen inspect --leaf-points`), so that every leaf's cost is
#     measured;
#   * no answer leaves the module's [U_MIN, U_MAX];
#   * the most instructions of a call stay within K_F32 / K_F64 times the
#     module's WORST_CASE_OPS (its static bound on float operations);
#   * the static tables in the image are no larger than the emitter states;
#   * the stack a call uses stays below the painted region.
#
# and prints per module the code and table bytes (arm-none-eabi-nm), the
# stack use and the instruction counts (min / median over the sampled
# states, max over all, max over the leaf states). Closing line:
# `N passed, N failed`; the exit status is non-zero on any failure.
#
# Tools: Debian's rustc-web, cargo-web and rust-web-src (for
# -Zbuild-std=core), binutils-arm-none-eabi and qemu-system-arm, installed
# with apt when missing (as root). The crates (cortex-m, cortex-m-rt,
# cortex-m-semihosting) come from crates.io through Cargo (firmware/Cargo.lock).
#
#   scripts/firmware-check.sh            build, run, check
#   FIRMWARE_KEEP=DIR scripts/...        also keep the raw outputs in DIR
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
fw_dir="$root/firmware"
target=thumbv7em-none-eabihf
export CARGO_TARGET_DIR="$fw_dir/target"
export CARGO_TERM_COLOR=never

# QEMU's virtual clock advances 2^ICOUNT_SHIFT ns per instruction
# (-icount), and SysTick counts the mps2 core clock of 25 MHz (40 ns a
# tick): 6.4 ticks an instruction, so a call's ticks give its instruction
# count exactly (the firmware rounds; one tick is 0.16 instructions) up to
# 2^24 / 6.4 = 2.6 million instructions.
ICOUNT_SHIFT=8
TICK_NS=40
# The image's calibration run (CAL line) may differ from the ideal ratio by
# the ticks that the reads of the counter around it straddle.
CAL_SLACK_TICKS=2

# Instructions per bounded float operation (WORST_CASE_OPS counts
# multiplies, adds, subtracts and comparisons; instructions also include
# the loads, the index arithmetic and the calls around them):
# * f32: the M4F has a single-precision FPU, an operation is one FPU
#   instruction plus its operand loads and index work, a few instructions;
#   limit 8 leaves room for the loop and call overhead around them;
# * f64: no double-precision FPU, each operation is a call into the
#   soft-float routines of compiler-builtins (__adddf3, __muldf3,
#   __aeabi_dcmple: 20 to 80 instructions each); limit 100 covers the
#   costliest routine with its call and operand moves.
K_F32=8
K_F64=100

# Stretch goals, reported (not failed): the most instructions
# of a call at most STRETCH_RATIO times the median, and at most
# STRETCH_F32_MAX for an f32 module.
STRETCH_RATIO=4
STRETCH_F32_MAX=1000

# Largest stack a call may use: below the 4096 painted bytes (a call that
# reached their end would show as all of them).
STACK_LIMIT=4000

# QEMU stops the image after this many seconds (it takes well under one).
QEMU_TIMEOUT=120

passed=0
failed=0
pass() { passed=$((passed + 1)); echo "ok:   $*"; }
fail() { failed=$((failed + 1)); echo "FAIL: $*"; }

# --- tools -----------------------------------------------------------------
missing=()
[ -x /usr/bin/rustc ] && /usr/bin/rustc --version >/dev/null 2>&1 || missing+=(rustc-web)
[ -x /usr/bin/cargo ] || missing+=(cargo-web)
[ -d /usr/lib/rustlib/src/rust/library ] || missing+=(rust-web-src)
command -v arm-none-eabi-ld >/dev/null || missing+=(binutils-arm-none-eabi)
command -v qemu-system-arm >/dev/null || missing+=(qemu-system-arm)
if [ ${#missing[@]} -gt 0 ]; then
    if [ "$(id -u)" != 0 ]; then
        echo "firmware-check: missing ${missing[*]}; install them as root: apt-get install ${missing[*]}" >&2
        exit 2
    fi
    echo "== apt-get install ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -q >/dev/null
    apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null
fi
echo "== tools: $(/usr/bin/rustc --version), $(qemu-system-arm --version | head -1)"
mpcgen="${MPCGEN:-$root/target/release/mpcgen}"
if [ ! -x "$mpcgen" ]; then
    (cd "$root" && CARGO_TARGET_DIR="$root/target" cargo build --quiet --release -p mpcgen)
    mpcgen="$root/target/release/mpcgen"
fi

# --- leaf states -------------------------------------------------------------
# A state on every walk of each module's tree from the root, written by
# mpcgen from the committed law files and built into the image (build.rs
# reads FIRMWARE_LEAF_POINTS). A file is replaced only when it changed, so
# that an unchanged set does not rebuild the image.
echo "== leaf states: mpcgen inspect --leaf-points of every law in generated/src"
pts="$CARGO_TARGET_DIR/leaf-points"
mkdir -p "$pts"
declare -A leaf_states leaf_walks leaf_note
for law in "$root"/generated/src/*.law.json; do
    m=$(basename "$law" .law.json)
    report=$("$mpcgen" inspect "$law" --leaf-points "$pts/$m.json.new")
    if cmp -s "$pts/$m.json.new" "$pts/$m.json"; then
        rm "$pts/$m.json.new"
    else
        mv "$pts/$m.json.new" "$pts/$m.json"
    fi
    # "FILE: S states on C of W walks from the root (L of the tree's N leaves, K LPs)"
    leaf_states[$m]=$(sed -n '1s/.*: \([0-9]*\) states on .*/\1/p' <<<"$report")
    leaf_walks[$m]=$(sed -n '1s/.* states on \([0-9]* of [0-9]* walks\) from the root (\([0-9]* of the tree.s [0-9]* leaves\).*/\1, \2/p' <<<"$report")
    leaf_note[$m]=""
    if grep -q '^walks with a flat cell' <<<"$report"; then
        leaf_note[$m]=" (the others flat: no state takes them)"
    fi
    if grep -q '^walks without a state' <<<"$report"; then
        leaf_note[$m]=" MISSED: $(grep '^walks without a state' <<<"$report")"
    fi
done
export FIRMWARE_LEAF_POINTS="$pts"

# --- build -----------------------------------------------------------------
cd "$fw_dir"
echo "== build firmware ($target, -Zbuild-std=core)"
RUSTC=/usr/bin/rustc RUSTC_BOOTSTRAP=1 /usr/bin/cargo build --quiet --release --locked \
    -Zbuild-std=core --target "$target"
echo "== build host twin"
RUSTC=/usr/bin/rustc /usr/bin/cargo build --quiet --release --locked
image="$CARGO_TARGET_DIR/$target/release/firmware"
host="$CARGO_TARGET_DIR/release/firmware"

out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

# --- run -------------------------------------------------------------------
echo "== run under QEMU (mps2-an386, -icount shift=$ICOUNT_SHIFT)"
start=$EPOCHREALTIME
set +e
timeout "$QEMU_TIMEOUT" qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic \
    -semihosting-config enable=on,target=native \
    -icount shift="$ICOUNT_SHIFT",align=off,sleep=off \
    -kernel "$image" >"$out/target.txt" 2>"$out/qemu.err"
qemu_rc=$?
set -e
end=$EPOCHREALTIME
"$host" >"$out/host.txt"
if [ -n "${FIRMWARE_KEEP:-}" ]; then
    mkdir -p "$FIRMWARE_KEEP"
    cp "$out/target.txt" "$out/host.txt" "$out/qemu.err" "$FIRMWARE_KEEP/"
fi
awk -v a="$start" -v b="$end" -v rc="$qemu_rc" 'BEGIN {printf "   QEMU ran %.2f s, exit status %d\n", b - a, rc}'

if [ "$qemu_rc" = 0 ] && grep -qx DONE "$out/target.txt"; then
    pass "the image ran to its end and exited through semihosting"
else
    fail "the image did not finish (exit status $qemu_rc): $(head -c 300 "$out/qemu.err")"
fi

# The clock: CAL ticks for its nops must be nops * 2^shift / 40 ns.
read -r cal_ticks cal_nops < <(awk '/^CAL /{split($2,a,"=");split($3,b,"=");print a[2], b[2]}' "$out/target.txt") || true
cal_ticks=${cal_ticks:-0}
cal_nops=${cal_nops:-1}
ideal=$(( cal_nops * (1 << ICOUNT_SHIFT) / TICK_NS ))
if [ $(( cal_ticks > ideal ? cal_ticks - ideal : ideal - cal_ticks )) -le $CAL_SLACK_TICKS ]; then
    pass "instruction clock: $cal_ticks ticks for $cal_nops nops (ideal $ideal)"
else
    fail "instruction clock: $cal_ticks ticks for $cal_nops nops, expected $ideal: instruction counts are wrong"
fi

# --- C ABI -----------------------------------------------------------------
# The headers of `mpcgen build --c-header` (the same modules as generated/,
# which `regen --check` keeps current), a C program compiled by the system
# `cc` against the host static library, fed the host twin's states.
echo "== C ABI: headers from mpcgen build --c-header, a C program against libfirmware.a"
mkdir -p "$out/c"
"$mpcgen" build "$root"/specs/*.json --out-dir "$out/c" --c-header --quiet >/dev/null
{
    for h in "$out"/c/*.h; do echo "#include \"$(basename "$h")\""; done
    printf '#define MODULES(X)'
    for h in "$out"/c/*.h; do printf ' X(%s)' "$(basename "$h" .h)"; done
    echo
} >"$out/modules.h"
mv "$out/modules.h" "$out/c/modules.h"
if cc -std=c99 -Wall -Wextra -Werror -O2 -I"$out/c" "$fw_dir/c/check.c" \
    "$CARGO_TARGET_DIR/release/libfirmware.a" -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc \
    -o "$out/c/check" 2>"$out/cc.err"; then
    grep '^ANS ' "$out/host.txt" | sed 's/ r=[^ ]*$//' >"$out/host-noregion.txt"
    if grep '^ANS ' "$out/host.txt" | "$out/c/check" >"$out/c.txt" 2>"$out/c.err" &&
        cmp -s "$out/c.txt" "$out/host-noregion.txt"; then
        pass "C ABI: $(wc -l <"$out/c.txt") answers of NAME_control bit for bit as the Rust modules'"
    else
        fail "C ABI: the C program's answers differ: $(head -c 300 "$out/c.err") $(diff "$out/c.txt" "$out/host-noregion.txt" | grep -m2 '^[<>]' | tr '\n' ' ')"
    fi
else
    fail "C ABI: the C program does not compile: $(head -c 500 "$out/cc.err")"
fi

# --- per module --------------------------------------------------------------
# (POSIX awk, as Debian's mawk: no strtonum.)
hexfn='function hex(s,  i, v) { v = 0; s = tolower(s); for (i = 1; i <= length(s); i++) v = v * 16 + index("0123456789abcdef", substr(s, i, 1)) - 1; return v }'

arm-none-eabi-nm -C -S "$image" >"$out/nm.txt"
modules=$(awk '/^MOD /{print $2}' "$out/host.txt")
rows=()
for m in $modules; do
    # Answers: the ANS and MOD lines of this module, target against host.
    grep -E "^(ANS|MOD) $m " "$out/host.txt" >"$out/$m.host"
    grep -E "^(ANS|MOD) $m " "$out/target.txt" >"$out/$m.target" || true
    states=$(grep -c "^ANS $m " "$out/$m.host")
    differing=$(diff "$out/$m.host" "$out/$m.target" | grep -c '^[<>]' || true)
    if [ "$differing" = 0 ]; then
        pass "$m: $states answers bit for bit as on the host"
    else
        fail "$m: $differing lines differ from the host's; first: $(diff "$out/$m.host" "$out/$m.target" | grep -m2 '^[<>]' | tr '\n' ' ')"
    fi
    real=$(awk -v m="$m" '$1=="MOD" && $2==m {split($3,a,"="); print a[2]}' "$out/$m.host")
    oob=$(awk -v m="$m" '$1=="MOD" && $2==m {split($6,a,"="); print a[2]}' "$out/$m.target")
    if [ "${oob:-x}" = 0 ]; then
        pass "$m: no input outside [U_MIN, U_MAX] on the target"
    else
        fail "$m: ${oob:-no} inputs outside [U_MIN, U_MAX] on the target"
    fi

    # Costs.
    read -r min med max leaf_max stack ops < <(awk -v m="$m" '$1=="COST" && $2==m {
        for (i = 3; i <= NF; i++) { split($i, kv, "="); v[kv[1]] = kv[2] }
        print v["min"], v["median"], v["max"], v["leaf_max"], v["stack"], v["worst_case_ops"] }' "$out/target.txt") || true
    min=${min:-0}; med=${med:-0}; max=${max:-0}; leaf_max=${leaf_max:-0}; stack=${stack:-0}; ops=${ops:-0}
    leaves=$(awk -v m="$m" '$1=="MOD" && $2==m {split($7,a,"="); print a[2]}' "$out/$m.target")
    if [ -n "${leaf_states[$m]:-}" ] && [ "${leaves:-x}" = "${leaf_states[$m]}" ] &&
        [ "${leaf_note[$m]}" = "${leaf_note[$m]#* MISSED}" ]; then
        pass "$m: ${leaves} leaf states run, on ${leaf_walks[$m]}${leaf_note[$m]}; at most $leaf_max instructions there"
    else
        fail "$m: ${leaves:-no} leaf states run, mpcgen wrote ${leaf_states[$m]:-none}${leaf_note[$m]:-}"
    fi
    if [ "$real" = f32 ]; then k=$K_F32; else k=$K_F64; fi
    if [ "$ops" -gt 0 ] && [ "$max" -le $((k * ops)) ]; then
        pass "$m: at most $max instructions <= $k x WORST_CASE_OPS ($ops) = $((k * ops))"
    else
        fail "$m: $max instructions exceed $k x WORST_CASE_OPS ($ops) = $((k * ops))"
    fi
    if [ "$stack" -gt 0 ] && [ "$stack" -lt "$STACK_LIMIT" ]; then
        pass "$m: $stack bytes of stack"
    else
        fail "$m: stack use $stack bytes not measured or beyond $STACK_LIMIT"
    fi

    # Bytes: code (functions of the module) and static tables (its
    # `static` items, which nm names) against the emitter's own figure.
    code=$(awk -v p="generated::$m::" "$hexfn"' ($3 ~ /^[tTW]$/) && index($4, p) == 1 {s += hex($2)} END {print s + 0}' "$out/nm.txt")
    tables=$(awk -v p="generated::$m::" "$hexfn"' ($3 ~ /^[rRdDbB]$/) && index($4, p) == 1 {s += hex($2)} END {print s + 0}' "$out/nm.txt")
    stated=$(sed -n 's/^\/\/! .* \([0-9]*\) table bytes\.$/\1/p' "$root/generated/src/$m.rs")
    # The linker keeps the tables that control() and region() read; it may
    # fold a tiny one into code (a one-law module's law), never add any.
    if [ -n "$stated" ] && [ "$tables" -le "$stated" ]; then
        pass "$m: $tables table bytes in the image, within the $stated the emitter states"
    else
        fail "$m: $tables table bytes in the image, more than the ${stated:-(none)} the emitter states"
    fi

    stretch="yes"
    if [ "$max" -gt $((STRETCH_RATIO * med)) ]; then stretch="no (max > ${STRETCH_RATIO}x median)"; fi
    if [ "$real" = f32 ] && [ "$max" -gt "$STRETCH_F32_MAX" ]; then stretch="no (max > $STRETCH_F32_MAX)"; fi
    rows+=("$(printf '%-18s %-4s %6s %6s %7s %6s %6s %7s %7s %7s %8s %6s  %s' \
        "$m" "$real" "$((states - ${leaves:-0}))" "${leaves:-0}" "$code" "$tables" "$stack" "$min" "$med" "$max" "$leaf_max" "$ops" "$stretch")")
done

softfloat=$(awk "$hexfn"' ($3 ~ /^[tTW]$/) && ($4 ~ /__(add|sub|mul|div)df3|__aeabi_(d|cdcmp|cdrcmp|dcmp)|__(eq|ne|le|ge|lt|gt|un)df2/) {s += hex($2)} END {print s + 0}' "$out/nm.txt")
echo
echo "Cortex-M4F (QEMU mps2-an386): bytes from arm-none-eabi-nm; instructions per control() call beyond an empty call: min and median over the sampled states, max over all states, leaf_max over the leaf states (one on every walk of the tree)"
printf '%-18s %-4s %6s %6s %7s %6s %6s %7s %7s %7s %8s %6s  %s\n' \
    module real states leaves code_B table_B stack_B min median max leaf_max bound "stretch (max <= ${STRETCH_RATIO}x median, f32 <= $STRETCH_F32_MAX)"
for r in "${rows[@]}"; do echo "$r"; done
echo "(f64 modules also use $softfloat bytes of shared soft-float routines; bound = WORST_CASE_OPS)"
echo
echo "$passed passed, $failed failed"
[ "$failed" = 0 ]
