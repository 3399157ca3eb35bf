//! Kernels compiled for the widest vector instructions of the processor they run on, chosen
//! at run time: AVX-512, AVX2 or the x86-64 baseline (SSE2), so that one binary runs on any
//! x86-64 machine and uses what it has. The bits are the same on every path: Rust never fuses
//! a multiplication and an addition into one rounding (FMA is not enabled here, and
//! `f64::mul_add` rounds once on every path), so the instructions change how many numbers
//! they hold and how many registers there are, never a result.

use std::sync::atomic::{AtomicBool, Ordering::Relaxed};

/// [`widest`] runs the baseline (set by [`baseline_only`]).
static BASELINE_ONLY: AtomicBool = AtomicBool::new(false);

/// From now on every kernel runs in the x86-64 baseline (`true`), or in the widest
/// instructions again (`false`): the tests check with it that both give the same bits.
pub fn baseline_only(on: bool) {
    BASELINE_ONLY.store(on, Relaxed);
}

/// `f()`, compiled for the widest vector instructions this processor has. `f` should be an
/// `#[inline(always)]` closure, and what it calls inline too: a function that is not inlined
/// into it is compiled for the baseline.
#[inline(always)]
pub fn widest<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if !BASELINE_ONLY.load(Relaxed) {
        if is_x86_feature_detected!("avx512f") {
            // SAFETY: the processor has AVX-512F, the one feature `avx512` enables
            return unsafe { avx512(f) };
        }
        if is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2, the one feature `avx2` enables
            return unsafe { avx2(f) };
        }
    }
    f()
}

/// `f()` in 512-bit vectors.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn avx512<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// `f()` in 256-bit vectors.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}
