//! The firmware image (thumbv7em-none-eabihf, QEMU `mps2-an386`) and its
//! host twin: the same suite ([`firmware::run_all`]), printed over
//! semihosting on the target and to standard output on the host.
//!
//! On the target every call is measured:
//!
//! * Instructions: SysTick counts down at the core clock, which QEMU
//!   derives from its virtual clock; with `-icount shift=S` the virtual
//!   clock advances exactly 2^S ns per executed instruction, so a call's
//!   instruction count is its tick count times 2^S / (tick period in ns).
//!   The image measures that ratio itself on a run of `CALIBRATION_NOPS`
//!   `nop`s and prints it (`CAL` line); the check script runs QEMU with
//!   [`ICOUNT_SHIFT`] and checks the ratio. A call's count is that of the
//!   call minus that of an empty call through the same function pointer.
//! * Stack: the words below the stack pointer are painted with
//!   [`PAINT`] before the call; the lowest word changed afterwards is the
//!   deepest the call reached (no interrupt is enabled, so only the call
//!   writes there).
//!
//! Lines added to the suite's (`firmware` crate docs):
//!
//! ```text
//! CAL ticks=<ticks of CALIBRATION_NOPS nops> nops=<CALIBRATION_NOPS>
//! COST <module> min=<insns> median=<insns> max=<insns> leaf_max=<insns> stack=<bytes> worst_case_ops=<ops>
//! DONE
//! ```
#![cfg_attr(target_os = "none", no_std, no_main)]
#![deny(missing_docs)]

#[cfg(target_os = "none")]
mod target {
    use core::fmt::Write;

    use cortex_m::peripheral::syst::SystClkSource;
    use cortex_m::peripheral::SYST;
    use cortex_m_rt::entry;
    use cortex_m_semihosting::{debug, hio};
    use firmware::{Cost, Meter, ModuleSummary, MAX_STATES};

    /// Word written below the stack pointer before a measured call.
    const PAINT: u32 = 0xC0DE_5AFE;

    /// Bytes painted below the stack pointer: far more than any generated
    /// module uses (a non-recursive walk over fixed-size arrays; the check
    /// script prints each module's stack), so a call that reached the end
    /// would show as this many bytes and fail the check script's stack
    /// limit.
    const PAINT_BYTES: usize = 4096;

    /// `nop`s of the calibration run (instructions per SysTick tick).
    pub const CALIBRATION_NOPS: u32 = 65536;

    /// SysTick's reload value: its 24-bit maximum.
    const RELOAD: u32 = 0x00FF_FFFF;

    /// The SysTick count now.
    #[inline(always)]
    fn now() -> u32 {
        SYST::get_current()
    }

    /// Ticks elapsed since `start` (the counter counts down and wraps at
    /// 2^24).
    #[inline(always)]
    fn since(start: u32) -> u32 {
        start.wrapping_sub(now()) & RELOAD
    }

    /// The current stack pointer.
    #[inline(always)]
    fn sp() -> usize {
        cortex_m::register::msp::read() as usize
    }

    /// Paints `PAINT_BYTES` below the stack pointer `top`.
    #[inline(always)]
    fn paint(top: usize) {
        let words = PAINT_BYTES / 4;
        let base = (top & !3) - PAINT_BYTES;
        for i in 0..words {
            // SAFETY: `[top - PAINT_BYTES, top)` lies in RAM below the
            // stack pointer (the stack has megabytes below it, see
            // memory.x), which no live value occupies; no interrupt is
            // enabled to use it concurrently.
            unsafe { core::ptr::write_volatile((base + 4 * i) as *mut u32, PAINT) };
        }
    }

    /// Bytes below `top` that are no longer `PAINT`.
    #[inline(always)]
    fn used(top: usize) -> u32 {
        let words = PAINT_BYTES / 4;
        let base = (top & !3) - PAINT_BYTES;
        for i in 0..words {
            // SAFETY: as in `paint`: RAM below the stack pointer, read only.
            let w = unsafe { core::ptr::read_volatile((base + 4 * i) as *const u32) };
            if w != PAINT {
                return ((top & !3) - (base + 4 * i)) as u32;
            }
        }
        0
    }

    /// Counts each call with SysTick and stack painting.
    struct Counted {
        /// Ticks of `CALIBRATION_NOPS` nops (the run minus an empty run).
        ticks_per_calibration: u32,
        /// Ticks of an empty measured call.
        empty_ticks: u32,
    }

    impl Counted {
        /// Instructions of `ticks` ticks (nearest integer).
        fn instructions(&self, ticks: u32) -> u32 {
            let t = u64::from(ticks) * u64::from(CALIBRATION_NOPS);
            let d = u64::from(self.ticks_per_calibration.max(1));
            ((t + d / 2) / d) as u32
        }
    }

    impl Meter for Counted {
        #[inline(always)]
        fn measure<T>(&mut self, f: impl FnOnce() -> T) -> (T, Option<Cost>) {
            let top = sp();
            paint(top);
            let start = now();
            let r = f();
            let ticks = since(start).saturating_sub(self.empty_ticks);
            let cost = Cost {
                instructions: self.instructions(ticks),
                stack_bytes: used(top),
            };
            (r, Some(cost))
        }
    }

    /// An empty call of the suite's shape, for the measurement's overhead.
    fn empty(_: &[f32; 3]) -> Option<[f32; 2]> {
        None
    }

    /// Ticks of `CALIBRATION_NOPS` nops, minus those of an empty run.
    fn calibrate() -> u32 {
        let start = now();
        let base = since(start);
        let start = now();
        for _ in 0..CALIBRATION_NOPS / 16 {
            // 16 nops a pass; the loop's own instructions are removed by
            // the second run below with twice the nops.
            nops16();
        }
        let once = since(start);
        let start = now();
        for _ in 0..CALIBRATION_NOPS / 16 {
            nops16();
            nops16();
        }
        let twice = since(start);
        let _ = base;
        twice.saturating_sub(once)
    }

    /// Sixteen `nop` instructions.
    #[inline(always)]
    fn nops16() {
        for _ in 0..16 {
            cortex_m::asm::nop();
        }
    }

    /// Writes a line over semihosting.
    fn host_write(text: &str) {
        if let Ok(mut out) = hio::hstdout() {
            let _ = out.write_str(text);
        }
    }

    #[entry]
    fn main() -> ! {
        let ok = run();
        debug::exit(if ok {
            debug::EXIT_SUCCESS
        } else {
            debug::EXIT_FAILURE
        });
        loop {
            cortex_m::asm::nop();
        }
    }

    /// Runs the suite; false when printing failed.
    fn run() -> bool {
        let Some(mut p) = cortex_m::Peripherals::take() else {
            return false;
        };
        p.SYST.set_clock_source(SystClkSource::Core);
        p.SYST.set_reload(RELOAD);
        p.SYST.clear_current();
        p.SYST.enable_counter();
        let ticks_per_calibration = calibrate();
        let mut meter = Counted {
            ticks_per_calibration,
            empty_ticks: 0,
        };
        let empty_fn = core::hint::black_box(empty as fn(&[f32; 3]) -> Option<[f32; 2]>);
        let x = core::hint::black_box([0.0f32; 3]);
        let mut empty_ticks = u32::MAX;
        for _ in 0..8 {
            let start = now();
            let _ = core::hint::black_box(empty_fn(&x));
            empty_ticks = empty_ticks.min(since(start));
        }
        meter.empty_ticks = empty_ticks;
        let mut out = firmware::LineWriter::new(host_write);
        let mut costs = [0u32; MAX_STATES];
        let cal = writeln!(
            out,
            "CAL ticks={ticks_per_calibration} nops={CALIBRATION_NOPS} empty_ticks={empty_ticks}"
        );
        let mut report =
            |name: &str, s: &ModuleSummary, ops: u32, out: &mut dyn Write| -> core::fmt::Result {
                writeln!(
                    out,
                    "COST {name} min={} median={} max={} leaf_max={} stack={} worst_case_ops={ops}",
                    s.min_instructions,
                    s.median_instructions,
                    s.max_instructions,
                    s.leaf_max_instructions,
                    s.max_stack
                )
            };
        let ran = firmware::run_all(&mut meter, &mut out, &mut costs, &mut report);
        let done = writeln!(out, "DONE");
        out.flush();
        cal.is_ok() && ran.is_ok() && done.is_ok()
    }
}

/// The host twin: the suite's lines on standard output, unmeasured.
#[cfg(not(target_os = "none"))]
fn main() {
    use std::io::Write as _;

    let mut text = String::new();
    let mut costs = vec![0u32; firmware::MAX_STATES];
    let mut report = |_: &str,
                      _: &firmware::ModuleSummary,
                      _: u32,
                      _: &mut dyn core::fmt::Write|
     -> core::fmt::Result { Ok(()) };
    let ran = firmware::run_all(&mut firmware::Unmetered, &mut text, &mut costs, &mut report);
    text.push_str("DONE\n");
    let written = std::io::stdout().lock().write_all(text.as_bytes());
    if ran.is_err() || written.is_err() {
        std::process::exit(1);
    }
}
