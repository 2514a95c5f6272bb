//! Run-time CPU feature detection for the hot loops: the binaries are built for the x86-64
//! baseline (they run on any x86-64), and the functions that carry the renderer's path loop and
//! traversal (`Integrator::render_pixel`, `Accel::intersect`, `Accel::occluded`) and the scan of
//! a P-NDF candidate list (`FootprintNdf::eval` in pnd-query) switch to copies compiled for
//! x86-64-v3 when the CPU has its features. Both copies do the same arithmetic
//! (Rust never contracts `a * b + c` into an FMA), so images do not depend on the CPU.

#[cfg(target_arch = "x86_64")]
use std::sync::OnceLock;

/// Whether this CPU runs x86-64-v3 code (AVX, AVX2, FMA, BMI1, BMI2, LZCNT, POPCNT: Haswell
/// and later), detected once. `PND_CPU=baseline` in the environment answers `false` (to measure
/// or test the baseline path on a v3 machine).
#[cfg(target_arch = "x86_64")]
#[inline]
pub fn has_x86_64_v3() -> bool {
    static V3: OnceLock<bool> = OnceLock::new();
    *V3.get_or_init(|| {
        std::env::var_os("PND_CPU").is_none_or(|v| v != "baseline")
            && std::is_x86_feature_detected!("avx")
            && std::is_x86_feature_detected!("avx2")
            && std::is_x86_feature_detected!("fma")
            && std::is_x86_feature_detected!("bmi1")
            && std::is_x86_feature_detected!("bmi2")
            && std::is_x86_feature_detected!("lzcnt")
            && std::is_x86_feature_detected!("popcnt")
    })
}
