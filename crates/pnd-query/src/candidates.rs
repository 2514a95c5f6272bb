//! The footprint P-NDF of one shading point as a flat list of its elements' truncated
//! conditionals: built by one u-only traversal, then evaluated and sampled without the tree.
//!
//! A shading point evaluates `D_P` several times for one footprint (light sample, MIS weight,
//! BSDF sample and its density). [`Query::eval`] walks the BVH each time and recomputes every
//! reached element's posterior. [`FootprintNdf`] walks it once with the u-tests only and keeps,
//! for every element whose [`posterior`] is `Some` (the u-pruned set `Query::eval` sums over), the
//! terms of `W · N_trunc(s; μ_s, Σ_s)` (derived in [`crate::contribution`]) precomputed:
//!
//! ```text
//! D_P(s) = Σ_i c_i · exp(−½ q_i(s)) · [q_i(s) ≤ S_TEST],   q_i(s) = (s − μ_i)ᵀ Σ_s,i⁻¹ (s − μ_i),
//! c_i = W_i / (2π · KAPPA · √det Σ_s,i)
//! ```
//!
//! so one term is five multiply-adds, a compare and (inside the truncation radius) one `exp`.
//! The truncation test and the `KAPPA` renormalisation are those of [`Posterior::density`]; the
//! BVH's s-pruning only skips elements whose truncated conditional is zero at `s`, so the sum has
//! the same non-zero terms in the same order as `Query::eval` and differs only by rounding.
//! Sampling picks a term by a binary search of the prefix sums of `W` (the order and the
//! `acc > u·Z` rule of `Query::sample`) and draws from its conditional with [`Posterior::sample`],
//! so its density is exactly `eval / Z` over the same list.

use glam::{Vec2, Vec3};
use pnd_format::Sym2;

use crate::contribution::{KAPPA, Posterior, S_TEST, posterior};
use crate::query::{Query, QueryStats};

const TWO_PI: f32 = core::f32::consts::TAU;

/// One element's truncated conditional, ready to evaluate.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Term {
    mean: [f32; 2],
    /// [`Posterior::shift`].
    shift: [f32; 2],
    /// `Σ_s⁻¹` as (xx, xy, yy), zero when `Σ_s` is not positive definite.
    inv: [f32; 3],
    /// `W / (2π KAPPA √det Σ_s)`, zero when `Σ_s` is not positive definite (as
    /// [`Posterior::density`] reads zero there).
    norm: f32,
}

/// What sampling needs beyond [`Term`]: the running sum of `W` up to and including this term,
/// and `Σ_s` (xx, xy, yy) for the Cholesky factor, computed at sample time.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Pick {
    prefix: f32,
    cov: [f32; 3],
}

/// A footprint's P-NDF as the list of its candidate elements (see the module docs): the matched
/// [`eval`](FootprintNdf::eval), [`pdf`](FootprintNdf::pdf) and [`sample`](FootprintNdf::sample)
/// of [`Query`] without a traversal per call. Build it with [`Query::footprint_ndf`], or refill
/// one with [`Query::footprint_ndf_into`] to reuse its buffers; no allocation per eval or sample.
#[derive(Clone, Default, PartialEq)]
pub struct FootprintNdf {
    terms: Vec<Term>,
    picks: Vec<Pick>,
    z: f32,
    mean_normal: Vec2,
}

impl core::fmt::Debug for FootprintNdf {
    /// The summary (a set can hold tens of thousands of terms).
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("FootprintNdf")
            .field("len", &self.len())
            .field("z", &self.z)
            .field("mean_normal", &self.mean_normal)
            .finish()
    }
}

impl FootprintNdf {
    /// An empty set (`Z = 0`, every eval 0, no sample), to be filled by
    /// [`Query::footprint_ndf_into`].
    pub fn new() -> Self {
        FootprintNdf { terms: Vec::new(), picks: Vec::new(), z: 0.0, mean_normal: Vec2::ZERO }
    }

    /// Number of candidate elements (with positive weight).
    pub fn len(&self) -> usize {
        self.terms.len()
    }

    pub fn is_empty(&self) -> bool {
        self.terms.is_empty()
    }

    /// `Z = Σ_i W_i`, summed in traversal order as [`Query::total_weight`].
    pub fn total_weight(&self) -> f32 {
        self.z
    }

    /// The weight-weighted mean normal `Σ W_i μ_s,i / Z` lifted to the hemisphere, as
    /// [`Query::mean_normal`]; `+z` when `Z` is not positive.
    pub fn mean_normal(&self) -> Vec3 {
        let s = self.mean_normal;
        Vec3::new(s.x, s.y, (1.0 - s.length_squared()).max(0.0).sqrt())
    }

    /// `D_P(s)`, equal to [`Query::eval`] up to rounding.
    pub fn eval(&self, s: Vec2) -> f32 {
        if !s.is_finite() {
            return 0.0;
        }
        let mut sum = 0.0f32;
        for t in &self.terms {
            let dx = s.x - t.mean[0];
            let dy = s.y - t.mean[1];
            let q = t.inv[0] * dx * dx + 2.0 * t.inv[1] * dx * dy + t.inv[2] * dy * dy;
            if q <= S_TEST {
                sum += t.norm * (-0.5 * q).exp();
            }
        }
        sum
    }

    /// [`FootprintNdf::eval`] counting the terms read (every term of the list) and those inside
    /// their truncation radius at `s` (the ones that contribute) in `stats`.
    pub fn eval_with_stats(&self, s: Vec2, stats: &mut QueryStats) -> f32 {
        stats.elements_evaluated += self.terms.len() as u64;
        let mut sum = 0.0f32;
        if s.is_finite() {
            for t in &self.terms {
                let dx = s.x - t.mean[0];
                let dy = s.y - t.mean[1];
                let q = t.inv[0] * dx * dx + 2.0 * t.inv[1] * dx * dy + t.inv[2] * dy * dy;
                if q <= S_TEST {
                    sum += t.norm * (-0.5 * q).exp();
                    stats.elements_contributing += 1;
                }
            }
        }
        sum
    }

    /// `D_P` for a half vector that varies over the footprint, `s(u) = s + H (u − u_p)` with `H`
    /// row-major (projected normal per UV unit), to first order in `H`: each element's integral
    /// `∫ Gp(u) G_i(u, s + H(u − u_p)) du` is `W_i N(s; μ_i + H P M⁻¹ e_i, σr² I + (J − H) Σ_u (J − H)ᵀ)`
    /// (docs/algorithms.md §5), whose covariance is taken as `Σ_s,i` (the `H` terms in it are
    /// smaller than σr wherever `|H| σh ≪ σr`, i.e. for elements much smaller than the
    /// footprint). With `H = 0` this is [`FootprintNdf::eval`].
    pub fn eval_with_gradient(&self, s: Vec2, h: [f32; 4]) -> f32 {
        if !s.is_finite() {
            return 0.0;
        }
        let mut sum = 0.0f32;
        for t in &self.terms {
            let dx = s.x - (t.mean[0] + h[0] * t.shift[0] + h[1] * t.shift[1]);
            let dy = s.y - (t.mean[1] + h[2] * t.shift[0] + h[3] * t.shift[1]);
            let q = t.inv[0] * dx * dx + 2.0 * t.inv[1] * dx * dy + t.inv[2] * dy * dy;
            if q <= S_TEST {
                sum += t.norm * (-0.5 * q).exp();
            }
        }
        sum
    }

    /// The density of [`FootprintNdf::sample`]: `eval(s) / Z`.
    pub fn pdf(&self, s: Vec2) -> f32 {
        if self.z.is_nan() || self.z <= 0.0 { 0.0 } else { self.eval(s) / self.z }
    }

    /// Draws `s` with density exactly [`FootprintNdf::pdf`]: term `i` with probability `W_i / Z`
    /// (`u1`), then `s` from its truncated conditional (`u2`, `u3`, as [`Posterior::sample`]).
    /// Returns `(s, pdf(s))`, or `None` when the set is empty or `s` falls outside the unit disk.
    pub fn sample(&self, u1: f32, u2: f32, u3: f32) -> Option<(Vec2, f32)> {
        if self.z.is_nan() || self.z <= 0.0 {
            return None;
        }
        let target = u1.clamp(0.0, 1.0) * self.z;
        // The first term whose running sum exceeds the target, or the last one (rounding).
        let i = self.picks.partition_point(|p| p.prefix <= target).min(self.picks.len().checked_sub(1)?);
        let t = &self.terms[i];
        let post = Posterior { weight: 0.0, mean: t.mean, shift: [0.0; 2], cov: self.picks[i].cov };
        let s = post.sample(u2, u3);
        let s = Vec2::new(s[0], s[1]);
        if s.is_nan() || s.length_squared() >= 1.0 {
            return None;
        }
        Some((s, self.eval(s) / self.z))
    }
}

impl<'v, 'a> Query<'v, 'a> {
    /// This footprint's candidate list (one u-only traversal).
    pub fn footprint_ndf(&self) -> FootprintNdf {
        let mut out = FootprintNdf::new();
        self.footprint_ndf_into(&mut out, &mut QueryStats::default());
        out
    }

    /// Clears `out` and refills it with this footprint's candidate list, reusing its buffers.
    pub fn footprint_ndf_into(&self, out: &mut FootprintNdf, stats: &mut QueryStats) {
        out.terms.clear();
        out.picks.clear();
        let mut z = 0.0f32;
        let mut m = [0.0f32; 2];
        self.traverse(None, stats, |e, p| {
            let Some(post) = posterior(e, p).filter(|post| post.weight > 0.0) else { return };
            z += post.weight;
            m[0] += post.weight * post.mean[0];
            m[1] += post.weight * post.mean[1];
            let c = Sym2::from_array(post.cov);
            let det = c.det();
            let (inv, norm) =
                if det > 0.0 { (c.inverse().to_array(), post.weight / (TWO_PI * KAPPA * det.sqrt())) } else { ([0.0; 3], 0.0) };
            out.terms.push(Term { mean: post.mean, shift: post.shift, inv, norm });
            out.picks.push(Pick { prefix: z, cov: post.cov });
        });
        out.z = z;
        out.mean_normal = if z > 0.0 {
            let s = Vec2::new(m[0] / z, m[1] / z);
            if s.length_squared() > 0.999_999 { s.normalize() * 0.999_999f32.sqrt() } else { s }
        } else {
            Vec2::ZERO
        };
    }
}
