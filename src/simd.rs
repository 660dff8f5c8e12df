//! The hot loops compiled twice: for the baseline x86-64 (SSE2) and with AVX2 enabled, chosen
//! once at run time by CPU detection (`DEMBREAK_BASELINE=1`, or [`force_baseline`], keeps the
//! baseline). The two versions are the same source, so the same IEEE operations in the same
//! order: wider registers and three-operand encodings change the speed, not the bits (Rust
//! never fuses a multiply and an add, so FMA is not enabled). On the AVX2 path the pair pass
//! also hands its force-bearing pairs to the hand-written 4-lane contact kernel
//! ([`crate::contact::lanes`]), which does the scalar law's operations per lane.
//! `tests/vector_paths.rs` runs both paths and compares every bit.

use std::sync::atomic::{AtomicU8, Ordering};

/// 0: not decided yet; 1: baseline; 2: AVX2.
static PATH: AtomicU8 = AtomicU8::new(0);

/// Do the hot loops run their AVX2 versions?
#[inline]
pub fn avx2() -> bool {
    match PATH.load(Ordering::Relaxed) {
        1 => false,
        2 => true,
        _ => {
            let on = detect() && std::env::var_os("DEMBREAK_BASELINE").is_none_or(|v| v.is_empty() || v == "0");
            PATH.store(if on { 2 } else { 1 }, Ordering::Relaxed);
            on
        }
    }
}

#[cfg(target_arch = "x86_64")]
fn detect() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}

#[cfg(not(target_arch = "x86_64"))]
fn detect() -> bool {
    false
}

/// Keep the baseline versions (`true`), or go back to detection (`false`): for tests that
/// compare the two. Affects the whole process.
pub fn force_baseline(on: bool) {
    PATH.store(if on { 1 } else { 0 }, Ordering::Relaxed);
}

/// Which version runs, for `run.json` and `--version`-style reports.
pub fn path_name() -> &'static str {
    if avx2() {
        "avx2"
    } else {
        "baseline"
    }
}

/// `f(c)`, with `f`'s body compiled for AVX2 when [`avx2`] (the body is inlined into this
/// call: pass a closure or an `#[inline(always)]` function).
#[inline(always)]
pub fn call<R>(f: &impl Fn(usize) -> R, c: usize) -> R {
    #[cfg(target_arch = "x86_64")]
    if avx2() {
        // SAFETY: the CPU has AVX2 (`avx2` detected it).
        return unsafe { call_avx2(f, c) };
    }
    f(c)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn call_avx2<R>(f: &impl Fn(usize) -> R, c: usize) -> R {
    f(c)
}
