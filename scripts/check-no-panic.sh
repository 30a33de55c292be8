#!/usr/bin/env bash
# Builds the no_std link probe (probe/: every generated module + runtime,
# panic = "abort", fat LTO) and fails if its object code references or
# defines any panic routine: with fat LTO only code reachable from the
# exported functions survives, so a panic symbol means a reachable panic path.
#
#   scripts/check-no-panic.sh              check probe/
#   scripts/check-no-panic.sh DIR          check another staticlib crate DIR
#   scripts/check-no-panic.sh --self-test  show that the check catches a
#                                          bounds-checked index (must fail)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"

# Symbols of core's panic machinery and the panic handler entry point.
pattern='panicking|panic_bounds_check|panic_fmt|panic_const|rust_begin_unwind|slice_(start|end)_index_len_fail|slice_index_order_fail|unwrap_failed|expect_failed|str_index_overflow_fail'

check() {
    local dir="$1"
    cargo build --release --quiet --manifest-path "$dir/Cargo.toml"
    local libs
    libs=$(find "$dir/target/release" -maxdepth 1 -name 'lib*.a')
    if [ -z "$libs" ]; then
        echo "check-no-panic: no static library built in $dir/target/release" >&2
        return 2
    fi
    local hits
    hits=$(nm -C $libs 2>/dev/null | grep -E "$pattern" || true)
    if [ -n "$hits" ]; then
        echo "check-no-panic: $dir references panic routines:" >&2
        echo "$hits" | sort -u | head -20 >&2
        return 1
    fi
    local exports
    exports=$(nm -C --defined-only $libs 2>/dev/null | grep -c ' T probe_' || true)
    echo "check-no-panic: $dir: no panic symbol ($exports exported probe functions)"
}

if [ "${1:-}" = "--self-test" ]; then
    tmp=$(mktemp -d)
    trap 'rm -rf "$tmp"' EXIT
    mkdir -p "$tmp/src"
    cat > "$tmp/Cargo.toml" <<'TOML'
[package]
name = "panicky"
version = "0.0.0"
edition = "2021"
[lib]
crate-type = ["staticlib"]
[profile.release]
panic = "abort"
lto = "fat"
[workspace]
TOML
    cat > "$tmp/src/lib.rs" <<'RS'
#![no_std]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! { loop {} }
static T: [u8; 3] = [1, 2, 3];
#[no_mangle]
pub extern "C" fn probe_bad(i: usize) -> u8 { T[i] }
RS
    if check "$tmp" 2>/dev/null; then
        echo "check-no-panic --self-test: FAILED: a bounds-checked index was not caught" >&2
        exit 1
    fi
    echo "check-no-panic --self-test: ok (a bounds-checked index is caught)"
    exit 0
fi

check "${1:-$root/probe}"
