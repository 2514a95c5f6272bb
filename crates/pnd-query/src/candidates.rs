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

use std::cell::{Cell, OnceCell, RefCell};

use glam::{Vec2, Vec3};
use pnd_format::{Sym2, exp_neg_half};

use crate::contribution::{KAPPA, Posterior, R_S, S_TEST, posterior};
use crate::ellipse::{Ellipse, gaussian_mass};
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

impl Term {
    /// The mean moved by `H · shift` (the half vector's gradient over the footprint, as
    /// [`FootprintNdf::eval_with_gradient`] reads it).
    #[inline(always)]
    fn moved_mean(&self, h: [f32; 4]) -> Vec2 {
        moved(self.mean, self.shift, h)
    }

    /// Whether `s` lies inside the truncation radius of this term centred at `m`
    /// (`q = (s − m)ᵀ Σ_s⁻¹ (s − m) ≤ S_TEST`, and the term not zero), and its value there,
    /// `c exp(−½ q)` (0 outside; `exp` only inside).
    #[inline(always)]
    fn at(&self, s: Vec2, m: Vec2) -> (bool, f32) {
        let q = quad(s, m, self.inv);
        let inside = q <= S_TEST && self.norm > 0.0;
        (inside, if inside { self.norm * exp_neg_half(q) } else { 0.0 })
    }
}

/// A term's mean `μ` moved by `H · shift` (`H` row-major).
#[inline(always)]
fn moved(mean: [f32; 2], shift: [f32; 2], h: [f32; 4]) -> Vec2 {
    Vec2::new(mean[0] + h[0] * shift[0] + h[1] * shift[1], mean[1] + h[2] * shift[0] + h[3] * shift[1])
}

/// `q = (s − m)ᵀ Σ⁻¹ (s − m)` with `Σ⁻¹ = inv` as (xx, xy, yy).
#[inline(always)]
fn quad(s: Vec2, m: Vec2, inv: [f32; 3]) -> f32 {
    let dx = s.x - m.x;
    let dy = s.y - m.y;
    inv[0] * dx * dx + 2.0 * inv[1] * dx * dy + inv[2] * dy * dy
}

/// Terms per [`TermBlock`].
const LANES: usize = 8;

/// [`LANES`] consecutive terms, field by field, so that a scan of the list evaluates them side
/// by side in vector registers. A list's last block is padded with zero terms (`norm` 0, never
/// inside), which the scan does not report.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
struct TermBlock {
    mean_x: [f32; LANES],
    mean_y: [f32; LANES],
    shift_x: [f32; LANES],
    shift_y: [f32; LANES],
    inv_xx: [f32; LANES],
    inv_xy: [f32; LANES],
    inv_yy: [f32; LANES],
    norm: [f32; LANES],
}

impl TermBlock {
    fn set(&mut self, l: usize, t: &Term) {
        self.mean_x[l] = t.mean[0];
        self.mean_y[l] = t.mean[1];
        self.shift_x[l] = t.shift[0];
        self.shift_y[l] = t.shift[1];
        self.inv_xx[l] = t.inv[0];
        self.inv_xy[l] = t.inv[1];
        self.inv_yy[l] = t.inv[2];
        self.norm[l] = t.norm;
    }

    /// [`Term::at`] of every lane at `s`, means moved by `H · shift` ([`Term::moved_mean`]),
    /// with the same functions, so each lane's value is the scalar one bit for bit; `exp` is
    /// taken in every lane and the value selected, so the lanes run side by side.
    #[inline(always)]
    fn at(&self, s: Vec2, h: [f32; 4]) -> ([bool; LANES], [f32; LANES]) {
        let mut inside = [false; LANES];
        let mut v = [0.0f32; LANES];
        for l in 0..LANES {
            let m = moved([self.mean_x[l], self.mean_y[l]], [self.shift_x[l], self.shift_y[l]], h);
            let q = quad(s, m, [self.inv_xx[l], self.inv_xy[l], self.inv_yy[l]]);
            // The flag stays in a local: reading it back from `inside` stopped LLVM from
            // vectorising the loop (the glint scene's scans then took 3× as long).
            let ins = q <= S_TEST && self.norm[l] > 0.0;
            let e = self.norm[l] * exp_neg_half(q);
            inside[l] = ins;
            v[l] = if ins { e } else { 0.0 };
        }
        (inside, v)
    }
}

/// What sampling needs beyond [`Term`]: the running sum of `W` up to and including this term,
/// and `Σ_s` (xx, xy, yy) for the Cholesky factor, computed at sample time.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Pick {
    prefix: f32,
    cov: [f32; 3],
    /// `W` of this term.
    weight: f32,
    /// Half-widths of the box around the truncation ellipse, `√(S_TEST Σ_kk)`.
    half: [f32; 2],
}

/// The s-index of a candidate list: a grid over the bounding rectangle of the terms' s-boxes (the
/// box around each term's truncation ellipse `q ≤ S_TEST`, half-widths `√(S_TEST Σ_xx)` and
/// `√(S_TEST Σ_yy)`), cells about as wide as the median box, each listing (in list order) the
/// terms whose box meets it. Terms whose box covers more than [`MAX_TERM_CELLS`] cells are kept
/// apart (`wide`) and read by every evaluation; lists shorter than [`MIN_INDEXED_TERMS`], and
/// lists whose terms overlap so much that an evaluation would read more than
/// [`MAX_READ_FRACTION`] of them anyway, are not indexed. An evaluation at `s` reads one cell: the terms
/// that can be non-zero there, not the whole list.
#[derive(Clone, Default, PartialEq)]
struct SIndex {
    lo: Vec2,
    hi: Vec2,
    /// Cells per unit of s.
    inv_cell: Vec2,
    nx: u32,
    ny: u32,
    /// `items[start[c]..start[c + 1]]` are the terms of cell `c = cy · nx + cx`.
    start: Vec<u32>,
    items: Vec<u32>,
    wide: Vec<u32>,
    /// Each term's box (x0, y0, x1, y1).
    boxes: Vec<[f32; 4]>,
    /// The largest `|shift|` component over the terms (for [`FootprintNdf::eval_with_gradient`]).
    max_shift: f32,
    /// Whether the grid exists: lists shorter than [`MIN_INDEXED_TERMS`] are scanned whole.
    built: bool,
}

/// Lists shorter than this are not indexed: scanning them costs less than building a grid.
const MIN_INDEXED_TERMS: usize = 256;

/// Evaluations of a list before its s-index is built: building it costs about as much as a
/// dozen scans of the list (measured on the glint demo, where lists are evaluated about ten
/// times each and indexing them made the render 20% slower). At 16 the README's glint scene
/// still built an index for most pixel lists at its 8 spp; 64 cuts that render's instructions
/// by 7% (callgrind, 64×48 pixels, one thread: 24.63 G → 22.88 G Ir, the same PNG).
const LAZY_INDEX_EVALS: u32 = 64;

/// Points at which [`SIndex::build`] probes how much of a list an evaluation would read.
const PROBES: usize = 4;

/// The index is built only when an evaluation would read at most this fraction of the list.
const MAX_READ_FRACTION: f32 = 0.25;

/// Most cells a term's box may cover in the grid; wider terms are read by every evaluation.
const MAX_TERM_CELLS: u32 = 16;

/// Most cells along an axis of an [`SIndex`].
const MAX_INDEX_CELLS: u32 = 64;

impl SIndex {
    /// The index of `terms` (with their `picks`' covariances).
    fn of(terms: &[Term], picks: &[Pick]) -> SIndex {
        let mut ix = SIndex::default();
        ix.build(terms, picks);
        ix
    }

    /// The cell of `p`, clamped to the grid.
    fn cell(&self, p: Vec2) -> (u32, u32) {
        let f = (p - self.lo) * self.inv_cell;
        let cx = (f.x.max(0.0) as u32).min(self.nx - 1);
        let cy = (f.y.max(0.0) as u32).min(self.ny - 1);
        (cx, cy)
    }

    /// Rebuilds the index of `terms` (with their `picks`' covariances), reusing the buffers.
    fn build(&mut self, terms: &[Term], picks: &[Pick]) {
        self.items.clear();
        self.wide.clear();
        self.boxes.clear();
        self.start.clear();
        self.nx = 0;
        self.ny = 0;
        self.max_shift = 0.0;
        self.built = false;
        if terms.len() < MIN_INDEXED_TERMS {
            return;
        }
        let (mut lo, mut hi) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
        let (mut wx, mut wy) = (Vec::with_capacity(terms.len()), Vec::with_capacity(terms.len()));
        for (t, p) in terms.iter().zip(picks) {
            self.max_shift = self.max_shift.max(t.shift[0].abs()).max(t.shift[1].abs());
            // A little wider than the ellipse, so rounding never leaves out a term the full sum
            // would read as inside.
            let half = Vec2::new((S_TEST * p.cov[0]).max(0.0).sqrt(), (S_TEST * p.cov[2]).max(0.0).sqrt()) * 1.001 + 1e-7;
            let m = Vec2::new(t.mean[0], t.mean[1]);
            let b = if t.norm > 0.0 && half.is_finite() && m.is_finite() {
                lo = lo.min(m - half);
                hi = hi.max(m + half);
                wx.push(2.0 * half.x);
                wy.push(2.0 * half.y);
                [m.x - half.x, m.y - half.y, m.x + half.x, m.y + half.y]
            } else {
                // Reads zero everywhere: in no cell.
                [f32::NAN; 4]
            };
            self.boxes.push(b);
        }
        if !self.max_shift.is_finite() {
            self.max_shift = f32::INFINITY;
        }
        if wx.is_empty() {
            return;
        }
        // The median box: a few wide terms do not coarsen the grid for the many small ones.
        let median = |v: &mut Vec<f32>| {
            let k = v.len() / 2;
            *v.select_nth_unstable_by(k, f32::total_cmp).1
        };
        let typical = Vec2::new(median(&mut wx), median(&mut wy));
        let extent = (hi - lo).max(Vec2::splat(1e-12));
        let cells = |e: f32, w: f32| ((e / w.max(1e-12)).floor() as u32).clamp(1, MAX_INDEX_CELLS);
        let (nx, ny) = (cells(extent.x, typical.x), cells(extent.y, typical.y));
        // Evaluations happen where the list's density is (its samples, lights in its lobes): the
        // terms a cell lists there are about those whose boxes contain the points drawn from
        // it. Probed at the means of [`PROBES`] terms spread over the list: where a large part
        // of the list overlaps them anyway (as on brushed or scratched maps), scanning it whole
        // is cheaper than building the grid.
        let mut hits = 0usize;
        let stride = (terms.len() / PROBES).max(1);
        for t in terms.iter().step_by(stride).take(PROBES) {
            let (x, y) = (t.mean[0], t.mean[1]);
            hits += self.boxes.iter().filter(|b| b[0] <= x && x <= b[2] && b[1] <= y && y <= b[3]).count();
        }
        let read = hits as f32 / (PROBES.min(terms.len()) * terms.len()) as f32;
        if read > MAX_READ_FRACTION {
            return;
        }
        *self = SIndex {
            lo,
            hi,
            inv_cell: Vec2::new(nx as f32, ny as f32) / extent,
            nx,
            ny,
            start: std::mem::take(&mut self.start),
            items: std::mem::take(&mut self.items),
            wide: std::mem::take(&mut self.wide),
            boxes: std::mem::take(&mut self.boxes),
            max_shift: self.max_shift,
            built: true,
        };
        self.start.resize((nx * ny + 1) as usize, 0);
        let range = |ix: &SIndex, b: &[f32; 4]| {
            let (x0, y0) = ix.cell(Vec2::new(b[0], b[1]));
            let (x1, y1) = ix.cell(Vec2::new(b[2], b[3]));
            (x0, y0, x1, y1)
        };
        // Counts, then offsets, then the lists (in term order within each cell).
        for (i, b) in self.boxes.iter().enumerate() {
            if b[0].is_nan() {
                continue;
            }
            let (x0, y0, x1, y1) = range(self, b);
            if (x1 - x0 + 1) * (y1 - y0 + 1) > MAX_TERM_CELLS {
                self.wide.push(i as u32);
                continue;
            }
            for cy in y0..=y1 {
                for cx in x0..=x1 {
                    self.start[(cy * nx + cx) as usize + 1] += 1;
                }
            }
        }
        for c in 1..self.start.len() {
            self.start[c] += self.start[c - 1];
        }
        let total = self.start[(nx * ny) as usize] as usize;
        self.items.resize(total, 0);
        let mut fill: Vec<u32> = self.start[..(nx * ny) as usize].to_vec();
        let mut w = 0usize;
        for (i, b) in self.boxes.iter().enumerate() {
            if b[0].is_nan() {
                continue;
            }
            if self.wide.get(w) == Some(&(i as u32)) {
                w += 1;
                continue;
            }
            let (x0, y0, x1, y1) = range(self, b);
            for cy in y0..=y1 {
                for cx in x0..=x1 {
                    let c = (cy * nx + cx) as usize;
                    self.items[fill[c] as usize] = i as u32;
                    fill[c] += 1;
                }
            }
        }
    }
}

/// A footprint's P-NDF as the list of its candidate elements (see the module docs): the matched
/// [`eval`](FootprintNdf::eval), [`pdf`](FootprintNdf::pdf) and [`sample`](FootprintNdf::sample)
/// of [`Query`] without a traversal per call. Build it with [`Query::footprint_ndf`], or refill
/// one with [`Query::footprint_ndf_into`] to reuse its buffers; no allocation per eval or sample.
#[derive(Clone, Default)]
pub struct FootprintNdf {
    terms: Vec<Term>,
    /// The same terms in blocks of [`LANES`], for the scans of the whole list.
    blocks: Vec<TermBlock>,
    picks: Vec<Pick>,
    z: f32,
    mean_normal: Vec2,
    /// Evaluations so far; the s-index is built at the [`LAZY_INDEX_EVALS`]-th.
    evals: Cell<u32>,
    index: OnceCell<SIndex>,
    /// The last few [`FootprintNdf::mass_in`]s: their inputs, terms, shares and totals, and the
    /// slot the next new one takes.
    ellipses: RefCell<[EllipseMemo; ELLIPSE_MEMOS]>,
    next_memo: Cell<usize>,
}

/// Light ellipses a list remembers ([`FootprintNdf::mass_in`]).
const ELLIPSE_MEMOS: usize = 4;

#[derive(Clone, Debug, Default)]
struct EllipseMemo {
    key: Option<([f32; 4], Ellipse)>,
    near: Vec<u32>,
    masses: Vec<f32>,
    /// Per term, the point of the ellipse nearest its (moved) mean, in the ellipse's
    /// coordinates: the mean itself when inside, else the boundary point towards it.
    at: Vec<Vec2>,
    total: f32,
    /// The last [`FootprintNdf::weighted_mass_in`] over this ellipse: the caller's key and sums.
    weighted: Option<([u32; 6], [f32; 2])>,
}

/// Two lists are equal when they hold the same terms (whether an index was built is not part of
/// the distribution).
impl PartialEq for FootprintNdf {
    fn eq(&self, other: &Self) -> bool {
        self.terms == other.terms && self.picks == other.picks && self.z == other.z && self.mean_normal == other.mean_normal
    }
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
        FootprintNdf {
            terms: Vec::new(),
            blocks: Vec::new(),
            picks: Vec::new(),
            z: 0.0,
            mean_normal: Vec2::ZERO,
            evals: Cell::new(0),
            index: OnceCell::new(),
            ellipses: RefCell::new(Default::default()),
            next_memo: Cell::new(0),
        }
    }

    /// Appends a term to the list and to its blocks.
    #[inline(always)]
    fn push_term(&mut self, t: Term) {
        let l = self.terms.len() % LANES;
        if l == 0 {
            self.blocks.push(TermBlock::default());
        }
        if let Some(b) = self.blocks.last_mut() {
            b.set(l, &t);
        }
        self.terms.push(t);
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

    /// `D_P(s)`, equal to [`Query::eval`] up to rounding: the terms of the s-index's cell at `s`
    /// (and the wide ones), in list order.
    pub fn eval(&self, s: Vec2) -> f32 {
        self.sum_at(s, [0.0; 4], &mut |_| {})
    }

    /// [`FootprintNdf::eval`] counting the terms read (those the s-index lists at `s`) and those
    /// inside their truncation radius at `s` (the ones that contribute) in `stats`.
    pub fn eval_with_stats(&self, s: Vec2, stats: &mut QueryStats) -> f32 {
        let mut contributing = 0u64;
        let mut read = 0u64;
        let v = self.sum_at(s, [0.0; 4], &mut |inside| {
            read += 1;
            contributing += inside as u64;
        });
        stats.elements_evaluated += read;
        stats.elements_contributing += contributing;
        v
    }

    /// `D_P` for a half vector that varies over the footprint, `s(u) = s + H (u − u_p)` with `H`
    /// row-major (projected normal per UV unit), to first order in `H`: each element's integral
    /// `∫ Gp(u) G_i(u, s + H(u − u_p)) du` is `W_i N(s; μ_i + H P M⁻¹ e_i, σr² I + (J − H) Σ_u (J − H)ᵀ)`
    /// (docs/algorithms.md §5), whose covariance is taken as `Σ_s,i` (the `H` terms in it are
    /// smaller than σr wherever `|H| σh ≪ σr`, i.e. for elements much smaller than the
    /// footprint). With `H = 0` this is [`FootprintNdf::eval`].
    pub fn eval_with_gradient(&self, s: Vec2, h: [f32; 4]) -> f32 {
        self.sum_at(s, h, &mut |_| {})
    }

    /// `Σ_i c_i exp(−½ q_i) [q_i ≤ S_TEST]` at `s` with the means moved by `H · shift_i`, over
    /// the terms the s-index can place within reach of `s`; `seen(inside)` is told of every term
    /// read. A term's mean moves by at most `r = (|H₀₀|+|H₀₁|, |H₁₀|+|H₁₁|) · max|shift|`, so
    /// the terms whose boxes meet the rectangle `s ± r` are all that can be non-zero; a term
    /// listed in several of the rectangle's cells is read in one of them only (the cell of the
    /// lower corner of its box's intersection with the rectangle).
    fn sum_at<F: FnMut(bool)>(&self, s: Vec2, h: [f32; 4], seen: &mut F) -> f32 {
        if !s.is_finite() || self.terms.is_empty() {
            return 0.0;
        }
        // A list evaluated a few times is scanned; one that keeps being evaluated (a pixel's
        // list at many samples per pixel) gets its index.
        let n = self.evals.get();
        self.evals.set(n.saturating_add(1));
        if n < LAZY_INDEX_EVALS {
            return self.sum_all(s, h, seen);
        }
        let ix = self.index.get_or_init(|| SIndex::of(&self.terms, &self.picks));
        let ms = ix.max_shift;
        let r = Vec2::new((h[0].abs() + h[1].abs()) * ms, (h[2].abs() + h[3].abs()) * ms);
        let moved = h != [0.0; 4];
        let term = |t: &Term, seen: &mut F| -> f32 {
            let (inside, v) = t.at(s, if moved { t.moved_mean(h) } else { Vec2::from(t.mean) });
            seen(inside);
            v
        };
        if !r.is_finite() || !ix.built {
            return self.sum_all(s, h, seen);
        }
        let mut sum = 0.0f32;
        for &i in &ix.wide {
            sum += term(&self.terms[i as usize], seen);
        }
        let (lo, hi) = (s - r, s + r);
        if ix.nx == 0 || hi.x < ix.lo.x || hi.y < ix.lo.y || lo.x > ix.hi.x || lo.y > ix.hi.y {
            return sum;
        }
        let (cx0, cy0) = ix.cell(lo);
        let (cx1, cy1) = ix.cell(hi);
        if cx0 == cx1 && cy0 == cy1 {
            let c = (cy0 * ix.nx + cx0) as usize;
            for &i in &ix.items[ix.start[c] as usize..ix.start[c + 1] as usize] {
                sum += term(&self.terms[i as usize], seen);
            }
            return sum;
        }
        for cy in cy0..=cy1 {
            for cx in cx0..=cx1 {
                let c = (cy * ix.nx + cx) as usize;
                for &i in &ix.items[ix.start[c] as usize..ix.start[c + 1] as usize] {
                    let b = &ix.boxes[i as usize];
                    let corner = Vec2::new(b[0].max(lo.x), b[1].max(lo.y));
                    if ix.cell(corner) == (cx, cy) {
                        sum += term(&self.terms[i as usize], seen);
                    }
                }
            }
        }
        sum
    }

    /// Every term, in list order (when the reach of `s` is not finite).
    fn sum_all<F: FnMut(bool)>(&self, s: Vec2, h: [f32; 4], seen: &mut F) -> f32 {
        #[cfg(target_arch = "x86_64")]
        if pnd_format::cpu::has_x86_64_v3() {
            // SAFETY: the CPU has every feature `sum_all_v3` is compiled for (checked above).
            return unsafe { self.sum_all_v3(s, h, seen) };
        }
        self.sum_all_body(s, h, seen)
    }

    /// [`FootprintNdf::sum_all`] compiled for x86-64-v3 (eight lanes per instruction).
    ///
    /// # Safety
    /// The CPU must have those features ([`pnd_format::cpu::has_x86_64_v3`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
    unsafe fn sum_all_v3<F: FnMut(bool)>(&self, s: Vec2, h: [f32; 4], seen: &mut F) -> f32 {
        self.sum_all_body(s, h, seen)
    }

    /// The scan: a block's terms evaluated side by side, then summed in list order (the order,
    /// and so the rounding, of a term-by-term loop).
    #[inline(always)]
    fn sum_all_body<F: FnMut(bool)>(&self, s: Vec2, h: [f32; 4], seen: &mut F) -> f32 {
        let mut sum = 0.0f32;
        let n = self.terms.len();
        for (b, block) in self.blocks.iter().enumerate() {
            let (inside, v) = block.at(s, h);
            let lanes = (n - b * LANES).min(LANES);
            for l in 0..lanes {
                seen(inside[l]);
                sum += v[l];
            }
        }
        sum
    }

    /// Term `i`'s mean moved by `H · shift_i` ([`Term::moved_mean`]).
    #[inline]
    fn moved_mean(&self, i: usize, h: [f32; 4]) -> Vec2 {
        self.terms[i].moved_mean(h)
    }

    /// Whether term `i` (its mean moved by `H · shift_i`) has a truncation box that meets the
    /// square `c ± r`, and is not zero.
    #[inline]
    fn near(&self, i: usize, c: Vec2, r: f32, h: [f32; 4]) -> bool {
        let p = &self.picks[i];
        let m = self.moved_mean(i, h);
        self.terms[i].norm > 0.0 && (m.x - c.x).abs() <= r + p.half[0] * 1.001 && (m.y - c.y).abs() <= r + p.half[1] * 1.001
    }

    /// Collects into `out` the terms (means moved by `H · shift`, see
    /// [`FootprintNdf::eval_with_gradient`]) whose truncation boxes meet the square `c ± r`, the
    /// only terms that are non-zero anywhere in it, and returns their weight `Z_near`: the
    /// support and normaliser of [`FootprintNdf::sample_among`] (docs/glints.md, "Sampling
    /// towards a light").
    pub fn near_terms(&self, c: Vec2, r: f32, h: [f32; 4], out: &mut Vec<u32>) -> f32 {
        out.clear();
        if !(c.is_finite() && r.is_finite() && h.iter().all(|x| x.is_finite())) {
            return 0.0;
        }
        let mut z = 0.0f32;
        for i in 0..self.terms.len() {
            if self.near(i, c, r, h) {
                out.push(i as u32);
                z += self.picks[i].weight;
            }
        }
        z
    }

    /// Draws `s` from the terms `near` (from [`FootprintNdf::near_terms`], with its `h` and
    /// weight `z_near`), means moved by `H · shift`: term `i` with probability `W_i / z_near`,
    /// then `s` from its truncated conditional. Returns `(s, pdf_among(s))`. Inside the square
    /// the terms were collected for, the density is `eval_with_gradient(s, H) / z_near`: a light
    /// whose half vectors lie in the square is reached by every term that can reflect it.
    pub fn sample_among(&self, near: &[u32], h: [f32; 4], z_near: f32, u: [f32; 3]) -> Option<(Vec2, f32)> {
        if !(z_near > 0.0 && z_near.is_finite()) || near.is_empty() {
            return None;
        }
        let target = u[0].clamp(0.0, 1.0) * z_near;
        let mut acc = 0.0f32;
        let mut pick = near[near.len() - 1] as usize;
        for &i in near {
            acc += self.picks[i as usize].weight;
            if acc > target {
                pick = i as usize;
                break;
            }
        }
        let s = self.draw(pick, self.moved_mean(pick, h), u[1], u[2])?;
        Some((s, self.pdf_among(near, s, h, z_near)))
    }

    /// The density of [`FootprintNdf::sample_among`]: the terms' sum at `s` over `z_near`.
    pub fn pdf_among(&self, near: &[u32], s: Vec2, h: [f32; 4], z_near: f32) -> f32 {
        if !(z_near > 0.0 && z_near.is_finite() && s.is_finite()) {
            return 0.0;
        }
        let mut sum = 0.0f32;
        for &i in near {
            let t = &self.terms[i as usize];
            sum += t.at(s, t.moved_mean(h)).1;
        }
        sum / z_near
    }

    /// The P-NDF's mass over the ellipse `e` of the s-plane, `∫_e D_P ds = Σ_i W_i P_i(e)`, with
    /// the means moved by `H · shift` (as [`FootprintNdf::eval_with_gradient`] reads them): the
    /// terms whose truncation boxes meet the box around `e`, each truncated conditional
    /// integrated over `e` by [`gaussian_mass`]. The terms and their shares are kept for
    /// [`FootprintNdf::sample_in`], and a repeated call with the same `h` and `e` (the camera
    /// samples of one pixel, shaded at its centre, for each of a few lights) returns them
    /// without recomputing.
    pub fn mass_in(&self, h: [f32; 4], e: &Ellipse) -> f32 {
        self.memo_slot(h, e).map_or(0.0, |k| self.ellipses.borrow()[k].total)
    }

    /// The memo slot holding `mass_in(h, e)`'s terms, filled now if none does (round robin over
    /// [`ELLIPSE_MEMOS`] slots, so a vertex lit by a few lights keeps each light's); `None` for
    /// input that is not finite.
    fn memo_slot(&self, h: [f32; 4], e: &Ellipse) -> Option<usize> {
        if !(h.iter().all(|x| x.is_finite()) && e.c.is_finite() && e.m.iter().all(|x| x.is_finite())) {
            return None;
        }
        let mut memos = self.ellipses.borrow_mut();
        if let Some(k) = memos.iter().position(|m| m.key == Some((h, *e))) {
            return Some(k);
        }
        let k = self.next_memo.get() % ELLIPSE_MEMOS;
        self.next_memo.set(k + 1);
        let EllipseMemo { key, near, masses, at, total, weighted } = &mut memos[k];
        *weighted = None;
        let half = e.half_extent();
        self.near_terms(e.c, half.x.max(half.y), h, near);
        masses.clear();
        at.clear();
        *total = 0.0;
        for &i in near.iter() {
            let i = i as usize;
            let p = &self.picks[i];
            let mean = self.moved_mean(i, h);
            let m = p.weight * gaussian_mass(mean, p.cov, e, R_S);
            masses.push(m);
            let v = e.coordinates(mean).unwrap_or(Vec2::ZERO);
            at.push(if v.length_squared() > 1.0 { v.normalize() } else { v });
            *total += m;
        }
        *key = Some((h, *e));
        Some(k)
    }

    /// [`FootprintNdf::mass_in`] term by term, weighed: `Σ_i m_i k(v_i)` over each term's share
    /// `m_i` of the mass over `e` and the point of `e` nearest its mean (ellipse coordinates
    /// `v_i`), for a caller whose factor varies across the ellipse; two factors at once,
    /// remembered with the ellipse: a repeated call with the same `h`, `e` and `key` (the
    /// camera samples of one pixel, shaded at its centre, which weigh the shares by the same
    /// factor) returns the sums without calling `k`. `key` must determine `k` (the caller's
    /// directions, as bits).
    pub fn weighted_mass_in(&self, h: [f32; 4], e: &Ellipse, key: [u32; 6], k: &mut dyn FnMut(Vec2) -> [f32; 2]) -> [f32; 2] {
        let Some(slot) = self.memo_slot(h, e) else { return [0.0; 2] };
        let mut memos = self.ellipses.borrow_mut();
        let memo = &mut memos[slot];
        if let Some((kk, sums)) = memo.weighted
            && kk == key
        {
            return sums;
        }
        let mut sums = [0.0f32; 2];
        for (&v, &m) in memo.at.iter().zip(&memo.masses) {
            if m > 0.0 {
                let [a, b] = k(v);
                sums[0] += m * a;
                sums[1] += m * b;
            }
        }
        memo.weighted = Some((key, sums));
        sums
    }

    /// A point of the ellipse `e` drawn from the P-NDF restricted to it, as the ellipse's
    /// coordinates `v` (`s = c + M v`, `|v| ≤ 1`): a term with probability proportional to its
    /// share of [`FootprintNdf::mass_in`], then `s` from its conditional, redrawn up to 8 times
    /// until it falls in `e`; failing that (a term that barely reaches the ellipse), the
    /// boundary point in the direction of the last draw. It places a shadow ray, so the
    /// restricted density need not be exact where a term meets the boundary.
    pub fn sample_in(&self, h: [f32; 4], e: &Ellipse, u: [f32; 3]) -> Option<Vec2> {
        let k = self.memo_slot(h, e)?;
        let memos = self.ellipses.borrow();
        let memo = &memos[k];
        let total = memo.total;
        if !(total > 0.0 && total.is_finite()) || memo.near.is_empty() {
            return None;
        }
        let target = u[0].clamp(0.0, 1.0) * total;
        let mut acc = 0.0f32;
        let mut pick = memo.near.len() - 1;
        for (k, &m) in memo.masses.iter().enumerate() {
            acc += m;
            if acc > target {
                pick = k;
                break;
            }
        }
        let i = memo.near[pick] as usize;
        let post = self.conditional(i, self.moved_mean(i, h));
        let mut v = Vec2::ZERO;
        let (mut u1, mut u2) = (u[1], u[2]);
        for _ in 0..8 {
            let s = post.sample(u1, u2);
            v = e.coordinates(Vec2::new(s[0], s[1]))?;
            if v.length_squared() <= 1.0 {
                return Some(v);
            }
            // The next draw from the same uniforms, moved by the golden ratio's fractions.
            u1 = (u1 + 0.618_034).fract();
            u2 = (u2 + 0.754_877_7).fract();
        }
        Some(v.normalize_or_zero())
    }

    /// The density of [`FootprintNdf::sample`]: `eval(s) / Z`.
    pub fn pdf(&self, s: Vec2) -> f32 {
        if self.z.is_nan() || self.z <= 0.0 { 0.0 } else { self.eval(s) / self.z }
    }

    /// Draws `s` with density exactly [`FootprintNdf::pdf`]: term `i` with probability `W_i / Z`
    /// (`u1`), then `s` from its truncated conditional (`u2`, `u3`, as [`Posterior::sample`]).
    /// Returns `(s, pdf(s))`, or `None` when the set is empty or `s` falls outside the unit disk.
    pub fn sample(&self, u1: f32, u2: f32, u3: f32) -> Option<(Vec2, f32)> {
        let s = self.sample_s(u1, u2, u3)?;
        Some((s, self.eval(s) / self.z))
    }

    /// The `s` of [`FootprintNdf::sample`] without its density (which reads the list once more:
    /// a caller that evaluates `D_P` at the sample anyway, as a BSDF does, saves that read).
    pub fn sample_s(&self, u1: f32, u2: f32, u3: f32) -> Option<Vec2> {
        if self.z.is_nan() || self.z <= 0.0 {
            return None;
        }
        let target = u1.clamp(0.0, 1.0) * self.z;
        // The first term whose running sum exceeds the target, or the last one (rounding).
        let i = self.picks.partition_point(|p| p.prefix <= target).min(self.picks.len().checked_sub(1)?);
        self.draw(i, Vec2::from(self.terms[i].mean), u2, u3)
    }

    /// Term `i`'s truncated conditional `N(m, Σ_s,i)` centred at `m` (its mean, or its mean
    /// moved by `H · shift`), to draw from.
    fn conditional(&self, i: usize, m: Vec2) -> Posterior {
        Posterior { weight: 0.0, mean: [m.x, m.y], shift: [0.0; 2], cov: self.picks[i].cov }
    }

    /// An `s` drawn with two uniforms from term `i`'s conditional centred at `m`, or `None` off
    /// the unit disk (no such normal).
    fn draw(&self, i: usize, m: Vec2, u1: f32, u2: f32) -> Option<Vec2> {
        let s = self.conditional(i, m).sample(u1, u2);
        let s = Vec2::new(s[0], s[1]);
        (!s.is_nan() && s.length_squared() < 1.0).then_some(s)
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
        out.blocks.clear();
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
            out.push_term(Term { mean: post.mean, shift: post.shift, inv, norm });
            let half = [(S_TEST * post.cov[0]).max(0.0).sqrt(), (S_TEST * post.cov[2]).max(0.0).sqrt()];
            out.picks.push(Pick { prefix: z, cov: post.cov, weight: post.weight, half });
        });
        out.evals.set(0);
        out.index = OnceCell::new();
        out.next_memo.set(0);
        for m in out.ellipses.get_mut() {
            m.key = None;
        }
        out.z = z;
        out.mean_normal = if z > 0.0 {
            let s = Vec2::new(m[0] / z, m[1] / z);
            if s.length_squared() > 0.999_999 { s.normalize() * 0.999_999f32.sqrt() } else { s }
        } else {
            Vec2::ZERO
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic stream of uniforms in [0, 1) (SplitMix64).
    fn uniforms(seed: u64) -> impl FnMut() -> f32 {
        let mut x = seed;
        move || {
            x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = x;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
        }
    }

    /// A list of `n` terms: small lobes spread over s, some wide ones, some not positive
    /// definite, with shifts, and its index.
    fn list(n: usize, seed: u64) -> FootprintNdf {
        let mut u = uniforms(seed);
        let mut out = FootprintNdf::new();
        let mut z = 0.0;
        for i in 0..n {
            let sd = if i % 50 == 7 { 0.3 } else { 0.004 + 0.008 * u() };
            let (a, b, rho) = (sd * (0.5 + u()), sd * (0.5 + u()), 1.8 * u() - 0.9);
            let cov = if i % 97 == 3 { [1e-4, 2e-4, 1e-4] } else { [a * a, rho * a * b, b * b] };
            let c = Sym2::from_array(cov);
            let det = c.det();
            let w = 0.1 + u();
            let (inv, norm) =
                if det > 0.0 { (c.inverse().to_array(), w / (TWO_PI * KAPPA * det.sqrt())) } else { ([0.0; 3], 0.0) };
            let mean = [0.8 * u() - 0.4, 0.5 * u() - 0.25];
            let shift = [0.2 * u() - 0.1, 0.2 * u() - 0.1];
            z += w;
            out.push_term(Term { mean, shift, inv, norm });
            let half = [(S_TEST * cov[0]).max(0.0).sqrt(), (S_TEST * cov[2]).max(0.0).sqrt()];
            out.picks.push(Pick { prefix: z, cov, weight: w, half });
        }
        out.z = z;
        out.evals.set(0);
        out.index = OnceCell::new();
        out
    }

    #[test]
    fn the_block_scan_sums_the_terms_one_by_one_bit_for_bit_on_the_baseline_and_the_dispatched_path() {
        for (n, seed) in (0..=17).map(|n| (n, 40 + n as u64)).chain([(300, 5), (3000, 6)]) {
            let l = list(n, seed);
            assert_eq!(l.blocks.len(), n.div_ceil(LANES));
            let mut u = uniforms(seed + 200);
            for k in 0..200 {
                let s = Vec2::new(0.9 * u() - 0.45, 0.6 * u() - 0.3);
                let h = if k % 2 == 0 { [0.0; 4] } else { [u() - 0.5, u() - 0.5, u() - 0.5, u() - 0.5] };
                let (mut sum, mut inside) = (0.0f32, 0u32);
                for t in &l.terms {
                    let (i, v) = t.at(s, t.moved_mean(h));
                    sum += v;
                    inside += i as u32;
                }
                for baseline in [false, true] {
                    let (mut seen, mut seen_inside) = (0usize, 0u32);
                    let mut report = |i: bool| {
                        seen += 1;
                        seen_inside += i as u32;
                    };
                    // The dispatched scan (x86-64-v3 where the CPU has it) and the baseline one.
                    let got = if baseline { l.sum_all_body(s, h, &mut report) } else { l.sum_all(s, h, &mut report) };
                    assert_eq!(got.to_bits(), sum.to_bits(), "n {n}, s {s}, h {h:?}: {got} against {sum}");
                    assert_eq!((seen, seen_inside), (n, inside), "n {n}, s {s}: terms reported");
                }
            }
        }
    }

    #[test]
    fn the_s_index_sums_exactly_the_terms_the_full_scan_finds_inside_with_and_without_a_gradient() {
        for (n, seed) in [(1usize, 1u64), (7, 2), (300, 3), (3000, 4)] {
            let l = list(n, seed);
            let mut u = uniforms(seed + 100);
            let mut nonzero = 0;
            for k in 0..2000 {
                let s = Vec2::new(1.2 * u() - 0.6, 0.8 * u() - 0.4);
                let h = match k % 3 {
                    0 => [0.0; 4],
                    1 => [0.05 * u() - 0.025, 0.05 * u() - 0.025, 0.05 * u() - 0.025, 0.05 * u() - 0.025],
                    _ => [2.0 * u() - 1.0, 2.0 * u() - 1.0, 2.0 * u() - 1.0, 2.0 * u() - 1.0],
                };
                let (mut inside_all, mut inside_indexed) = (0u32, 0u32);
                let all = l.sum_all(s, h, &mut |i| inside_all += i as u32);
                let indexed = l.sum_at(s, h, &mut |i| inside_indexed += i as u32);
                assert_eq!(inside_indexed, inside_all, "n {n}, s {s}, h {h:?}: terms inside");
                assert!((indexed - all).abs() <= 1e-5 * all.abs() + 1e-30, "n {n}, s {s}, h {h:?}: {indexed} vs {all}");
                nonzero += (all > 0.0) as u32;
            }
            assert!(n < 10 || nonzero > 200, "n {n}: only {nonzero} points where the list is non-zero");
        }
    }

    /// The BSDF's sampler without the density (`sample_s`) draws exactly the `s` of `sample`,
    /// and declines exactly where it does, so a renderer using it renders the same image; the
    /// density `sample` reports is `eval / Z` (to rounding: the s-index sums in another order).
    #[test]
    fn sample_s_draws_the_same_s_as_sample_and_sample_reports_eval_over_z() {
        let l = list(300, 5);
        let mut u = uniforms(77);
        let mut drawn = 0;
        for _ in 0..5000 {
            let (a, b, c) = (u(), u(), u());
            let full = l.sample(a, b, c);
            assert_eq!(l.sample_s(a, b, c), full.map(|(s, _)| s));
            if let Some((s, pdf)) = full {
                drawn += 1;
                let want = l.eval(s) / l.total_weight();
                assert!((pdf - want).abs() <= 1e-6 * want, "pdf {pdf}, eval/Z {want}");
            }
        }
        assert!(drawn > 4000, "only {drawn} of 5000 draws landed");
    }

    #[test]
    fn sampling_the_terms_near_a_square_has_density_d_over_their_weight_inside_it() {
        // With the means moved by a gradient H: E[D_H(s)/pdf_near(s) · 1_A(s)] over draws of
        // sample_among = ∫_A D_H ds (A the square), checked against a midpoint quadrature of
        // eval_with_gradient; tolerance 4 standard errors of the
        // estimate plus the quadrature's own error.
        let l = list(400, 11);
        let (c, r) = (Vec2::new(0.05, -0.02), 0.03);
        let h = [0.02, -0.01, 0.005, 0.03];
        let mut near = Vec::new();
        let z = l.near_terms(c, r, h, &mut near);
        assert!(z > 0.0 && z < l.total_weight(), "near weight {z} of {}", l.total_weight());
        let mut u = uniforms(12);
        let n = 200_000;
        let (mut sum, mut sq) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let Some((s, pdf)) = l.sample_among(&near, h, z, [u(), u(), u()]) else { continue };
            assert!((pdf - l.pdf_among(&near, s, h, z)).abs() <= 1e-6 * pdf, "reported density");
            let inside = (s - c).abs().max_element() <= r;
            if inside {
                let d = l.eval_with_gradient(s, h);
                assert!((pdf * z - d).abs() <= 1e-4 * d + 1e-6, "inside: pdf·z = D");
                let v = (d / pdf) as f64;
                sum += v;
                sq += v * v;
            }
        }
        let mean = sum / n as f64;
        let se = ((sq / n as f64 - mean * mean) / n as f64).sqrt();
        let (k, grad) = (400, h);
        let h = 2.0 * r / k as f32;
        let mut quad = 0.0f64;
        for i in 0..k {
            for j in 0..k {
                let s = c - Vec2::splat(r) + Vec2::new((i as f32 + 0.5) * h, (j as f32 + 0.5) * h);
                quad += (l.eval_with_gradient(s, grad) * h * h) as f64;
            }
        }
        assert!((mean - quad).abs() < 4.0 * se + 0.01 * quad, "{mean} ± {se} against ∫_A D = {quad}");
    }

    #[test]
    fn the_s_index_reads_a_small_part_of_a_long_list() {
        let l = list(3000, 5);
        let mut u = uniforms(6);
        let (mut read, mut inside) = (0u64, 0u64);
        for _ in 0..2000 {
            let s = Vec2::new(0.8 * u() - 0.4, 0.5 * u() - 0.25);
            l.sum_at(s, [0.0; 4], &mut |i| {
                read += 1;
                inside += i as u64;
            });
        }
        // 2000 evaluations of a 3000-term list read 6 M terms without the index.
        assert!(read < 2000 * 3000 / 10, "{read} terms read");
        assert!(inside * 10 >= read, "{inside} of {read} read terms contribute");
    }
}
