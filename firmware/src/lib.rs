//! The firmware's test suite, shared by the Cortex-M4F image and its host
//! twin (the same `main.rs` built for the host): every generated module's
//! `control()` over one deterministic set of states, each answer printed as
//! a line of bit patterns in hex, so that the two builds can be compared
//! byte for byte.
//!
//! The states of a module: a lattice over its box, fixed probes (centre,
//! just outside, NaN, infinity) and seeded random states, the *sampled*
//! states whose median cost is reported; then its *leaf states*, one on
//! every walk of its tree from the root (`mpcgen inspect --leaf-points`,
//! read by `build.rs`), so that the most a call costs is measured at every
//! leaf.
//!
//! Lines (one per state, then one per module):
//!
//! ```text
//! ANS <module> <k> <x bits ...> -> <u bits ...> r=<region> | none
//! MOD <module> real=f32|f64 states=N feasible=N out_of_bounds=N leaf_states=N
//! ```
//!
//! The target adds measurement lines (`COST`, see `main.rs`) that the host
//! cannot produce; the comparison reads the `ANS` and `MOD` lines only.
// `no_std` on the target; on the host the static library links `std`,
// whose panic handler it needs (the code uses `core` alone either way).
#![cfg_attr(target_os = "none", no_std)]
// `deny`, not `forbid`: the C ABI's exported symbol names (`c_abi`) are
// allowed one by one; nothing in the crate is `unsafe`.
#![deny(unsafe_code)]
#![deny(missing_docs)]

use core::fmt::{self, Write};

pub mod c_abi;

/// The leaf states of each module (`build.rs`, from `FIRMWARE_LEAF_POINTS`).
mod leaf_points {
    include!(concat!(env!("OUT_DIR"), "/leaf_points.rs"));
}
pub use leaf_points::leaf_states;

/// The target's panic handler (in the library, so that its static library
/// links on the target too): the suite has no panic path, and a panic ends
/// the run with a failure status.
#[cfg(target_os = "none")]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    cortex_m_semihosting::debug::exit(cortex_m_semihosting::debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::nop();
    }
}

/// A float type of a generated module (`f32` or `f64`).
pub trait Float: Copy + PartialOrd + fmt::Debug {
    /// The name of the type.
    const NAME: &'static str;
    /// Hex digits of its bit pattern.
    const HEX_DIGITS: usize;
    /// `v` rounded to this type.
    fn from_f64(v: f64) -> Self;
    /// The value as `f64` (exact).
    fn to_f64(self) -> f64;
    /// The bit pattern, widened to `u64`.
    fn bits(self) -> u64;
}

impl Float for f32 {
    const NAME: &'static str = "f32";
    const HEX_DIGITS: usize = 8;
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    fn bits(self) -> u64 {
        u64::from(self.to_bits())
    }
}

impl Float for f64 {
    const NAME: &'static str = "f64";
    const HEX_DIGITS: usize = 16;
    fn from_f64(v: f64) -> Self {
        v
    }
    fn to_f64(self) -> f64 {
        self
    }
    fn bits(self) -> u64 {
        self.to_bits()
    }
}

/// What one measured call cost on the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Cost {
    /// Instructions executed by the call, beyond those of an empty call
    /// through the same function pointer.
    pub instructions: u32,
    /// Bytes of stack below the caller's stack pointer that the call wrote.
    pub stack_bytes: u32,
}

/// How the suite runs one call: plainly on the host, counted on the target.
pub trait Meter {
    /// Runs `f` once and returns its result with its cost (`None` where the
    /// platform cannot measure).
    fn measure<T>(&mut self, f: impl FnOnce() -> T) -> (T, Option<Cost>);
}

/// A [`Meter`] that measures nothing (the host twin).
#[derive(Debug, Default)]
pub struct Unmetered;

impl Meter for Unmetered {
    fn measure<T>(&mut self, f: impl FnOnce() -> T) -> (T, Option<Cost>) {
        (f(), None)
    }
}

/// Seeded random states per module, uniform in the region box.
pub const RANDOM_STATES: usize = 1000;

/// Largest number of lattice points per module (a `k`-per-axis lattice over
/// the box, `k^n` at most this).
pub const MAX_LATTICE: usize = 256;

/// Most sampled states of one module: the lattice, the fixed probes and
/// the random states (the leaf states come after them).
pub const MAX_STATES: usize = MAX_LATTICE + N_PROBES + RANDOM_STATES;

/// Fixed probes per module: the box's centre, just outside its corners,
/// non-finite, far outside.
const N_PROBES: usize = 6;

/// SplitMix64: a small, portable generator (the same stream on every
/// target), seeded per module.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator with seed `seed`.
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform `f64` in `[0, 1)` (53 random bits).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// The seed of module `name`: FNV-1a of its name, so that adding a module
/// leaves the others' states unchanged.
pub fn seed_of(name: &str) -> u64 {
    name.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Lattice points per axis for dimension `n`: the largest `k ≥ 2` with
/// `k^n ≤ MAX_LATTICE` (2 when even that is more; [`lattice_len`] then
/// keeps the first `MAX_LATTICE` points).
pub fn lattice_per_axis(n: usize) -> usize {
    let mut k = 2usize;
    while (k + 1)
        .checked_pow(n as u32)
        .is_some_and(|p| p <= MAX_LATTICE)
    {
        k += 1;
    }
    k
}

/// Points of the lattice of dimension `n`: `k^n` for `k` =
/// [`lattice_per_axis`], at most [`MAX_LATTICE`].
pub fn lattice_len(n: usize) -> usize {
    let per_axis = lattice_per_axis(n);
    per_axis
        .checked_pow(n as u32)
        .map_or(MAX_LATTICE, |p| p.min(MAX_LATTICE))
}

/// The fixed probes: the centre, just outside the box's low and high
/// corners, a NaN, an infinity, and the centre moved past the box on the
/// first axis. `k` selects one; coordinates are in `f64`.
fn probe(k: usize, j: usize, lo: f64, hi: f64) -> f64 {
    let mid = 0.5 * (lo + hi);
    let width = hi - lo;
    match k {
        0 => mid,
        1 => lo - 0.01 * width,
        2 => hi + 0.01 * width,
        3 if j == 0 => f64::NAN,
        4 if j == 0 => f64::INFINITY,
        5 if j == 0 => hi + 0.5 * width,
        _ => mid,
    }
}

/// State `k` of a module's set (`k < count`), in `f64` before rounding to
/// the module's type: the lattice first (its points include the box
/// corners), then the probes, then the random states.
pub fn state<const NX: usize>(
    k: usize,
    lo: &[f64; NX],
    hi: &[f64; NX],
    rng: &mut SplitMix64,
) -> [f64; NX] {
    let per_axis = lattice_per_axis(NX);
    let lattice = lattice_len(NX);
    let mut x = [0.0; NX];
    if k < lattice {
        let mut rest = k;
        for (j, xj) in x.iter_mut().enumerate() {
            let i = rest % per_axis;
            rest /= per_axis;
            let t = i as f64 / (per_axis - 1) as f64;
            *xj = if i + 1 == per_axis {
                hi[j]
            } else {
                lo[j] + t * (hi[j] - lo[j])
            };
        }
    } else if k < lattice + N_PROBES {
        for (j, xj) in x.iter_mut().enumerate() {
            *xj = probe(k - lattice, j, lo[j], hi[j]);
        }
    } else {
        for (j, xj) in x.iter_mut().enumerate() {
            *xj = lo[j] + rng.unit() * (hi[j] - lo[j]);
        }
    }
    x
}

/// Number of states in the set of an `NX`-dimensional module.
pub fn state_count(nx: usize) -> usize {
    lattice_len(nx) + N_PROBES + RANDOM_STATES
}

/// A module as the suite sees it: its name, entry point, box and input
/// bounds.
pub struct Module<R: Float, const NX: usize, const NU: usize> {
    /// The module's name.
    pub name: &'static str,
    /// Its `control()`.
    pub control: fn(&[R; NX]) -> Option<[R; NU]>,
    /// Its `region()`.
    pub region: fn(&[R; NX]) -> Option<usize>,
    /// `X_MIN`.
    pub x_min: [R; NX],
    /// `X_MAX`.
    pub x_max: [R; NX],
    /// `U_MIN`.
    pub u_min: [R; NU],
    /// `U_MAX`.
    pub u_max: [R; NU],
    /// `WORST_CASE_OPS`: the static bound on one call's operations.
    pub worst_case_ops: u32,
}

/// What one module's run found.
#[derive(Debug, Clone, Copy, Default)]
pub struct ModuleSummary {
    /// States run (sampled and leaf states).
    pub states: usize,
    /// Leaf states run (after the sampled states).
    pub leaf_states: usize,
    /// States with an answer.
    pub feasible: usize,
    /// Answers with an input outside `[U_MIN, U_MAX]`.
    pub out_of_bounds: usize,
    /// Fewest instructions of a call (target only).
    pub min_instructions: u32,
    /// Median instructions of a call over the sampled states (target only).
    pub median_instructions: u32,
    /// Most instructions of a call, leaf states included (target only).
    pub max_instructions: u32,
    /// Most instructions of a call at a leaf state (target only).
    pub leaf_max_instructions: u32,
    /// Most stack bytes of a call (target only).
    pub max_stack: u32,
    /// Whether costs were measured.
    pub measured: bool,
}

/// Writes `v` as `digits` hex digits.
fn hex(out: &mut dyn Write, v: u64, digits: usize) -> fmt::Result {
    match digits {
        8 => write!(out, "{v:08x}"),
        _ => write!(out, "{v:016x}"),
    }
}

/// Runs `module` over its sampled states and then its `leaf` states (flat,
/// `NX` values a state; a remainder is ignored), writing one `ANS` line per
/// state and the `MOD` line; `costs` receives each sampled call's
/// instruction count (it holds at least [`MAX_STATES`] entries) for the
/// median.
pub fn run_module<R: Float, M: Meter, const NX: usize, const NU: usize>(
    module: &Module<R, NX, NU>,
    leaf: &[f64],
    meter: &mut M,
    out: &mut dyn Write,
    costs: &mut [u32],
) -> Result<ModuleSummary, fmt::Error> {
    let mut lo = [0.0; NX];
    let mut hi = [0.0; NX];
    for j in 0..NX {
        lo[j] = module.x_min[j].to_f64();
        hi[j] = module.x_max[j].to_f64();
    }
    let mut rng = SplitMix64::new(seed_of(module.name));
    let count = state_count(NX).min(costs.len());
    let leaf_states = leaf.len().checked_div(NX).unwrap_or(0);
    let mut s = ModuleSummary {
        states: count + leaf_states,
        leaf_states,
        min_instructions: u32::MAX,
        ..ModuleSummary::default()
    };
    for k in 0..count + leaf_states {
        let xf = match k.checked_sub(count) {
            None => state(k, &lo, &hi, &mut rng),
            Some(j) => {
                let mut x = [0.0; NX];
                x.copy_from_slice(&leaf[j * NX..(j + 1) * NX]);
                x
            }
        };
        let cost = run_state(module, &xf, k, meter, out, &mut s)?;
        match (cost, costs.get_mut(k)) {
            (Some(c), Some(slot)) if k < count => *slot = c,
            (Some(c), _) => s.leaf_max_instructions = s.leaf_max_instructions.max(c),
            (None, _) => {}
        }
    }
    if s.measured {
        let measured = &mut costs[..count];
        measured.sort_unstable();
        s.median_instructions = measured[count / 2];
    } else {
        s.min_instructions = 0;
    }
    writeln!(
        out,
        "MOD {} real={} states={} feasible={} out_of_bounds={} leaf_states={}",
        module.name,
        R::NAME,
        s.states,
        s.feasible,
        s.out_of_bounds,
        s.leaf_states
    )?;
    Ok(s)
}

/// Runs `module` at state `k` (`xf`, rounded to `R`), writes its `ANS` line
/// and adds it to `s`; the call's instructions when measured.
fn run_state<R: Float, M: Meter, const NX: usize, const NU: usize>(
    module: &Module<R, NX, NU>,
    xf: &[f64; NX],
    k: usize,
    meter: &mut M,
    out: &mut dyn Write,
    s: &mut ModuleSummary,
) -> Result<Option<u32>, fmt::Error> {
    let control = core::hint::black_box(module.control);
    let mut x = [R::from_f64(0.0); NX];
    for (xi, v) in x.iter_mut().zip(xf.iter()) {
        *xi = R::from_f64(*v);
    }
    let x = core::hint::black_box(x);
    let (u, cost) = meter.measure(|| control(&x));
    if let Some(c) = cost {
        s.measured = true;
        s.min_instructions = s.min_instructions.min(c.instructions);
        s.max_instructions = s.max_instructions.max(c.instructions);
        s.max_stack = s.max_stack.max(c.stack_bytes);
    }
    write!(out, "ANS {} {k}", module.name)?;
    for v in x.iter() {
        out.write_char(' ')?;
        hex(out, v.bits(), R::HEX_DIGITS)?;
    }
    out.write_str(" ->")?;
    match u {
        Some(u) => {
            s.feasible += 1;
            let inside = u
                .iter()
                .zip(module.u_min.iter().zip(module.u_max.iter()))
                .all(|(v, (l, h))| *l <= *v && *v <= *h);
            if !inside {
                s.out_of_bounds += 1;
            }
            for v in u.iter() {
                out.write_char(' ')?;
                hex(out, v.bits(), R::HEX_DIGITS)?;
            }
            match (module.region)(&x) {
                Some(r) => write!(out, " r={r}")?,
                None => out.write_str(" r=none")?,
            }
        }
        None => out.write_str(" none")?,
    }
    out.write_char('\n')?;
    Ok(cost.map(|c| c.instructions))
}

/// A line buffer that hands each complete line to `sink` (the target's
/// semihosting write: one host call per line instead of one per piece).
pub struct LineWriter<F: FnMut(&str)> {
    buf: [u8; 512],
    len: usize,
    sink: F,
}

impl<F: FnMut(&str)> LineWriter<F> {
    /// A writer that passes every line (with its newline) to `sink`.
    pub fn new(sink: F) -> Self {
        LineWriter {
            buf: [0; 512],
            len: 0,
            sink,
        }
    }

    /// Passes what is buffered to the sink.
    pub fn flush(&mut self) {
        if let Ok(text) = core::str::from_utf8(&self.buf[..self.len]) {
            (self.sink)(text);
        }
        self.len = 0;
    }
}

impl<F: FnMut(&str)> Write for LineWriter<F> {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        for b in s.bytes() {
            if self.len == self.buf.len() {
                self.flush();
            }
            self.buf[self.len] = b;
            self.len += 1;
            if b == b'\n' {
                self.flush();
            }
        }
        Ok(())
    }
}

/// Runs every generated module (`generated::for_each_module!`) with
/// `meter`, writing its lines to `out`, and calls `report` with each
/// module's name, summary and `WORST_CASE_OPS`.
pub fn run_all<M: Meter>(
    meter: &mut M,
    out: &mut dyn Write,
    costs: &mut [u32],
    report: &mut dyn FnMut(&str, &ModuleSummary, u32, &mut dyn Write) -> fmt::Result,
) -> fmt::Result {
    macro_rules! one {
        ($name:ident) => {{
            use generated::$name as m;
            let module = Module::<m::Real, { m::N_X }, { m::N_U }> {
                name: stringify!($name),
                control: m::control,
                region: m::region,
                x_min: m::X_MIN,
                x_max: m::X_MAX,
                u_min: m::U_MIN,
                u_max: m::U_MAX,
                worst_case_ops: m::WORST_CASE_OPS,
            };
            let s = run_module(&module, leaf_states(module.name), meter, out, costs)?;
            report(module.name, &s, module.worst_case_ops, out)?;
        }};
    }
    generated::for_each_module!(one);
    Ok(())
}
