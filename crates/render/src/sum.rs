//! Exact sums of camera samples: a pixel is the exact sum of its samples' radiance, rounded once.
//!
//! Floating-point addition is not associative, so a pixel summed in sample order cannot be
//! recomposed from the sums of two passes (samples `0..8` and `8..16`) or of two machines. An
//! [`ExactSum`] holds the sum of any number (up to 2³²) of finite `f32` values without rounding:
//! a two's-complement fixed-point number of [`DIGITS`] 32-bit digits whose last bit is 2⁻¹⁴⁹ (the
//! smallest `f32` subnormal) and whose range covers 2³² values of the largest `f32` (Kulisch's
//! exact accumulator). Adding sums is therefore exact, associative and commutative, and the pixel
//! value [`ExactSum::mean`] — the sum rounded to the nearest `f64`, divided by the sample count in
//! `f64`, rounded to `f32` — depends only on which samples were added, never on their order or
//! on how they were split into parts. This is what makes `render merge` bit-identical to one
//! process (docs/farm.md, "Why the merge is exact").

use glam::Vec3;

/// Number of 32-bit digits of an [`ExactSum`]: bits 2⁻¹⁴⁹ … 2¹⁷⁰ (finite `f32` values reach
/// 2¹²⁸, and 2³² of them 2¹⁶⁰), the top bit being the sign.
pub const DIGITS: usize = 10;

/// Additions after which the digits are normalised (each addition adds less than 2³² to a digit,
/// an `i64` digit holds 2³¹ of them).
const NORMALIZE_EVERY: u32 = 1 << 30;

/// The exact sum of finite `f32` values (see the module documentation).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ExactSum {
    /// Digit `d` weighs 2^(32·d − 149). Between normalisations a digit may exceed 32 bits.
    digits: [i64; DIGITS],
    /// Additions since the last normalisation.
    pending: u32,
}

impl ExactSum {
    /// Adds `v` exactly. Non-finite values are ignored (the integrator drops them before).
    #[inline]
    pub fn add(&mut self, v: f32) {
        let bits = v.to_bits();
        let exp = (bits >> 23) & 0xff;
        if exp == 0xff {
            return;
        }
        let frac = (bits & 0x7f_ffff) as u64;
        let (mantissa, pos) = if exp == 0 { (frac, 0) } else { (frac | 0x80_0000, exp - 1) };
        if mantissa == 0 {
            return;
        }
        // v = ±mantissa · 2^(pos − 149): mantissa (24 bits) placed at bit `pos`.
        let (d, shift) = ((pos / 32) as usize, pos % 32);
        let wide = mantissa << shift;
        let (lo, hi) = ((wide & 0xffff_ffff) as i64, (wide >> 32) as i64);
        let sign = if bits >> 31 == 1 { -1 } else { 1 };
        self.digits[d] += sign * lo;
        self.digits[d + 1] += sign * hi;
        self.pending += 1;
        if self.pending >= NORMALIZE_EVERY {
            self.normalize();
        }
    }

    /// Adds another exact sum.
    pub fn add_sum(&mut self, other: &ExactSum) {
        let (a, b) = (self.normalized(), other.normalized());
        let mut digits = [0i64; DIGITS];
        for (d, (x, y)) in digits.iter_mut().zip(a.iter().zip(&b)) {
            // Normalised digits are below 2³², so their sum cannot overflow.
            *d = x + y;
        }
        *self = ExactSum { digits, pending: 1 };
        self.normalize();
    }

    /// Propagates carries so that digits `0..DIGITS−1` lie in `[0, 2³²)` (the top digit holds the
    /// sign).
    fn normalize(&mut self) {
        for d in 0..DIGITS - 1 {
            let carry = self.digits[d] >> 32;
            self.digits[d] -= carry << 32;
            self.digits[d + 1] += carry;
        }
        self.pending = 0;
    }

    /// The digits after carry propagation: `0..DIGITS−1` in `[0, 2³²)`, the last one signed.
    fn normalized(&self) -> [i64; DIGITS] {
        let mut s = *self;
        if s.pending > 0 {
            s.normalize();
        }
        s.digits
    }

    /// The sum as 32-bit two's-complement digits, least significant first (digit `d` weighs
    /// 2^(32·d − 149)): the lossless form `render --tile` stores.
    pub fn to_digits(&self) -> [u32; DIGITS] {
        self.normalized().map(|d| d as u32)
    }

    /// The sum [`to_digits`](Self::to_digits) returned.
    pub fn from_digits(digits: [u32; DIGITS]) -> Self {
        let mut out = [0i64; DIGITS];
        for (o, d) in out.iter_mut().zip(digits) {
            *o = d as i64;
        }
        // The top digit carries the sign.
        out[DIGITS - 1] = digits[DIGITS - 1] as i32 as i64;
        ExactSum { digits: out, pending: 0 }
    }

    /// Whether the sum is exactly zero.
    pub fn is_zero(&self) -> bool {
        self.normalized().iter().all(|&d| d == 0)
    }

    /// The sum rounded to the nearest `f64` (ties to even).
    pub fn to_f64(&self) -> f64 {
        let mut d = self.normalized();
        let negative = d[DIGITS - 1] < 0;
        if negative {
            for x in d.iter_mut() {
                *x = -*x;
            }
            let mut s = ExactSum { digits: d, pending: 1 };
            s.normalize();
            d = s.digits;
        }
        let Some(top) = d.iter().rposition(|&x| x != 0) else { return 0.0 };
        // The top three digits (at least 65 significant bits) and a sticky bit for the rest make
        // the conversion of the 96-bit window to f64 round exactly as the whole number would.
        let base = top.max(2) - 2;
        let mut window: u128 = 0;
        for k in (base..=top.max(2)).rev() {
            window = (window << 32) | d[k] as u32 as u128;
        }
        if d[..base].iter().any(|&x| x != 0) {
            window |= 1;
        }
        // 2^(32·base − 149) is a normal f64 for every base (−149 … 139).
        let scale = f64::from_bits(((32 * base as i64 - 149 + 1023) as u64) << 52);
        let magnitude = window as f64 * scale;
        if negative { -magnitude } else { magnitude }
    }

    /// The mean of `count` samples summed here: the `f64` sum divided by `count`, rounded to
    /// `f32` (0 for no samples).
    pub fn mean(&self, count: u32) -> f32 {
        if count == 0 { 0.0 } else { (self.to_f64() / count as f64) as f32 }
    }
}

/// The exact sums of a pixel's three colour channels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RgbSum(pub [ExactSum; 3]);

impl RgbSum {
    /// Adds one sample's radiance.
    #[inline]
    pub fn add(&mut self, v: Vec3) {
        for (s, c) in self.0.iter_mut().zip(v.to_array()) {
            s.add(c);
        }
    }

    /// Adds another pixel's sums.
    pub fn add_sum(&mut self, other: &RgbSum) {
        for (s, o) in self.0.iter_mut().zip(&other.0) {
            s.add_sum(o);
        }
    }

    /// The pixel value of `count` samples ([`ExactSum::mean`] per channel).
    pub fn mean(&self, count: u32) -> Vec3 {
        Vec3::from_array(self.0.map(|s| s.mean(count)))
    }

    /// The digits of each channel ([`ExactSum::to_digits`]).
    pub fn to_digits(&self) -> [[u32; DIGITS]; 3] {
        self.0.map(|s| s.to_digits())
    }

    pub fn from_digits(digits: [[u32; DIGITS]; 3]) -> Self {
        RgbSum(digits.map(ExactSum::from_digits))
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn sum_of(values: &[f32]) -> ExactSum {
        let mut s = ExactSum::default();
        for &v in values {
            s.add(v);
        }
        s
    }

    #[test]
    fn small_sums_are_exact_and_round_like_f64() {
        assert_eq!(sum_of(&[]).to_f64(), 0.0);
        assert_eq!(sum_of(&[1.5, 2.25, -0.75]).to_f64(), 3.0);
        // 2^100 + 1 + (−2^100) = 1 exactly (f32 or f64 arithmetic would give 0).
        let big = 2f32.powi(100);
        assert_eq!(sum_of(&[big, 1.0, -big]).to_f64(), 1.0);
        // The extremes: the smallest subnormal and the largest finite value, many times.
        let tiny = f32::from_bits(1);
        assert_eq!(sum_of(&[tiny, tiny, tiny]).to_f64(), 3.0 * tiny as f64);
        assert_eq!(sum_of(&[f32::MAX; 4]).to_f64(), 4.0 * f32::MAX as f64);
        assert_eq!(sum_of(&[-f32::MAX, -f32::MAX]).to_f64(), -2.0 * f32::MAX as f64);
        assert_eq!(sum_of(&[f32::NAN, f32::INFINITY, 2.0]).to_f64(), 2.0);
        assert_eq!(sum_of(&[f32::MAX, f32::MAX]).mean(2), f32::MAX, "the mean of large values does not overflow");
        assert_eq!(sum_of(&[1.0, 2.0]).mean(0), 0.0);
        // Ties round to even: 2^53 + 1 is halfway between two f64 values.
        let s = sum_of(&[2f32.powi(53), 1.0]);
        assert_eq!(s.to_f64(), 2f64.powi(53));
        let s = sum_of(&[2f32.powi(53), 1.0, 2f32.powi(-60)]);
        assert_eq!(s.to_f64(), 2f64.powi(53) + 2.0, "a sticky bit below the window breaks the tie upwards");
    }

    #[test]
    fn digits_round_trip_through_storage_including_negative_sums() {
        for values in [&[1.0f32, 1e-30, 3e20][..], &[-5.0, 1e-40], &[0.0], &[-f32::MAX, -f32::MAX, -1e-45]] {
            let s = sum_of(values);
            let back = ExactSum::from_digits(s.to_digits());
            assert_eq!(back.to_digits(), s.to_digits());
            assert_eq!(back.to_f64(), s.to_f64());
        }
        assert!(sum_of(&[3.0, -3.0]).is_zero());
    }

    proptest! {
        /// Split anywhere, summed in any order: the same digits, hence the same mean bits.
        #[test]
        fn sums_of_parts_equal_the_sum_of_the_whole(
            values in proptest::collection::vec(prop_oneof![any::<f32>(), -1e3f32..1e3, 0f32..1e-3], 0..40),
            cut in 0usize..40,
        ) {
            let cut = cut.min(values.len());
            let whole = sum_of(&values);
            let mut parts = sum_of(&values[cut..]);
            parts.add_sum(&sum_of(&values[..cut]));
            prop_assert_eq!(parts.to_digits(), whole.to_digits());
            let mut reversed: Vec<f32> = values.clone();
            reversed.reverse();
            prop_assert_eq!(sum_of(&reversed).to_digits(), whole.to_digits());
            prop_assert_eq!(parts.mean(values.len() as u32).to_bits(), whole.mean(values.len() as u32).to_bits());
            // Against f64 arithmetic where f64 is exact (values of a narrow range).
            let finite: Vec<f32> = values.iter().copied().filter(|v| v.is_finite() && v.abs() < 1e3 && v.abs() > 1e-3).collect();
            let exact: f64 = finite.iter().map(|&v| v as f64).sum();
            prop_assert_eq!(sum_of(&finite).to_f64(), exact);
        }
    }
}
