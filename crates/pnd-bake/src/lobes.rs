//! Multi-lobe coarse levels: every cell of level k+1 holds 1 to `kmax` lobes found by greedy
//! agglomerative clustering of the lobes of the level-k cells it covers, and the measured
//! distance of each level's cell normal distributions from level 0's (docs/algorithms.md §2).
//!
//! A single moment-matched Gaussian per cell (LEAN/LEADR-style filtering) turns a groove's two
//! normal lobes, or a cell of differently tilted flakes, into one wide lobe in between. Here a
//! cell keeps every lobe whose merge would cost more than its share of an error budget, so
//! smooth regions get one lobe, a groove two, flakes as many as they have (Zhu, Xu, Wang 2019,
//! "4D microfacet trees", cluster the elements of a region adaptively in the same spirit).
//!
//! **Merge order.** The pair of least Runnalls cost (Runnalls 2007, "Kullback–Leibler approach
//! to Gaussian mixture reduction", eq. 21) on the lobes' s-marginals,
//! `B(i, j) = ½[(w_i + w_j) ln det S_ij − w_i ln det S_i − w_j ln det S_j]`, with `S_ij` the
//! moment-matched marginal of the pair, is merged first.
//!
//! **Stopping rule.** Merging stops when no more than `kmax` lobes remain and the next merge
//! would push the L1 error spent in this cell, `Σ ∫|f_pair − g_merged| ds` over the merges made,
//! above `eps` times the cell's weight. Each merge's L1 error is estimated as
//! `2 E_{s~f}[(1 − g/f)⁺]` (both sides carry the same weight, so `∫|f − g| = 2∫(f − g)⁺`) at 16
//! fixed points per side.
//!
//! **Element form.** A merged lobe keeps its weight, 4D mean, u-covariance and s-marginal
//! covariance exactly. The element stores an isotropic conditional precision τ; the
//! anisotropic excess of the true conditional covariance `C = Σss − J Σus` over its smallest
//! eigenvalue is folded into the regression: `J'` with `J' Σuu J'ᵀ = Σss − τ⁻¹ I`, chosen
//! closest to the regression `J` (orthogonal Procrustes on `J Σuu^{1/2}`). What changes is only
//! the u–s cross-covariance within the lobe, which the footprints a coarse level serves (two
//! cells or more) do not resolve.

use pnd_format::{Element, exp_neg_half};
use rayon::prelude::*;

use crate::levels::{Fine, Moments, coarser_grid, moments, span};

/// The lobes of every cell of one level, in row-major cell order: cell `c` holds
/// `elements[offsets[c]..offsets[c + 1]]`.
#[derive(Clone, Debug, Default)]
pub struct CellLobes {
    pub elements: Vec<Element>,
    pub offsets: Vec<u32>,
}

impl CellLobes {
    /// One lobe per cell (level 0 in grid order).
    pub fn single(elements: Vec<Element>) -> Self {
        let offsets = (0..=elements.len() as u32).collect();
        CellLobes { elements, offsets }
    }

    pub fn cells(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    pub fn cell(&self, c: usize) -> &[Element] {
        &self.elements[self.offsets[c] as usize..self.offsets[c + 1] as usize]
    }

    /// Most lobes of any cell.
    pub fn max_lobes(&self) -> u32 {
        self.offsets.windows(2).map(|w| w[1] - w[0]).max().unwrap_or(0)
    }
}

/// The finer level a coarse level is built from (and measured against).
#[derive(Clone, Copy, Debug)]
pub enum FineCells<'a> {
    /// Level 0: one element per cell.
    Level0(Fine<'a>),
    Lobes(&'a CellLobes),
}

impl<'a> FineCells<'a> {
    pub fn cell(&self, g: usize) -> &'a [Element] {
        match self {
            FineCells::Level0(f) => std::slice::from_ref(f.get(g)),
            FineCells::Lobes(c) => c.cell(g),
        }
    }
}

/// `Σ w_k (Σ_k + (μ_k − μ)(μ_k − μ)ᵀ) / W` of two moment sets (the standard moment-preserving
/// merge of mixture components).
pub(crate) fn combine(a: &Moments, b: &Moments) -> Moments {
    let w = a.w + b.w;
    let mut mean = [0.0; 4];
    for k in 0..4 {
        mean[k] = (a.w * a.mean[k] + b.w * b.mean[k]) / w;
    }
    let mut cov = [[0.0; 4]; 4];
    for m in [a, b] {
        for i in 0..4 {
            for j in 0..4 {
                cov[i][j] += m.w * (m.cov[i][j] + (m.mean[i] - mean[i]) * (m.mean[j] - mean[j])) / w;
            }
        }
    }
    Moments { w, mean, cov }
}

/// The s-marginal (weight, mean, covariance) of the moment-matched merge of `a` and `b`, without
/// forming the full 4D merge.
fn merged_s(a: &Moments, b: &Moments) -> (f64, [f64; 2], [f64; 3]) {
    let w = a.w + b.w;
    let (fa, fb) = (a.w / w, b.w / w);
    let m = [fa * a.mean[2] + fb * b.mean[2], fa * a.mean[3] + fb * b.mean[3]];
    let d = |x: &Moments| [x.mean[2] - m[0], x.mean[3] - m[1]];
    let (da, db) = (d(a), d(b));
    let c = |x: &Moments, dx: [f64; 2], f: f64| {
        [
            f * (x.cov[2][2] + dx[0] * dx[0]),
            f * (0.5 * (x.cov[2][3] + x.cov[3][2]) + dx[0] * dx[1]),
            f * (x.cov[3][3] + dx[1] * dx[1]),
        ]
    };
    let (ca, cb) = (c(a, da, fa), c(b, db, fb));
    (w, m, [ca[0] + cb[0], ca[1] + cb[1], ca[2] + cb[2]])
}

/// A symmetric 2×2 `(xx, xy, yy)` in f64.
type S2 = [f64; 3];
/// A general 2×2, row-major.
type M2 = [[f64; 2]; 2];

fn det2(m: S2) -> f64 {
    m[0] * m[2] - m[1] * m[1]
}

/// The s-marginal covariance of `m` (kept exactly by [`to_element`]).
fn s_marginal(m: &Moments) -> S2 {
    let c = &m.cov;
    [c[2][2], 0.5 * (c[2][3] + c[3][2]), c[3][3]]
}

/// Eigenvalues `λ1 ≤ λ2` of a symmetric 2×2 and a unit eigenvector of `λ2`.
fn eig2(m: S2) -> (f64, f64, [f64; 2]) {
    let [xx, xy, yy] = m;
    let mean = 0.5 * (xx + yy);
    let r = (0.25 * (xx - yy) * (xx - yy) + xy * xy).sqrt();
    let (l1, l2) = (mean - r, mean + r);
    let v = if xy != 0.0 {
        [xy, l2 - xx]
    } else if xx >= yy {
        [1.0, 0.0]
    } else {
        [0.0, 1.0]
    };
    let n = (v[0] * v[0] + v[1] * v[1]).sqrt();
    (l1, l2, [v[0] / n, v[1] / n])
}

/// The symmetric square root of a PSD 2×2 (negative eigenvalues clamped to 0).
fn sqrt2(m: S2) -> M2 {
    let (l1, l2, v) = eig2(m);
    let (a, b) = (l2.max(0.0).sqrt(), l1.max(0.0).sqrt());
    let w = [-v[1], v[0]];
    [
        [a * v[0] * v[0] + b * w[0] * w[0], a * v[0] * v[1] + b * w[0] * w[1]],
        [a * v[1] * v[0] + b * w[1] * w[0], a * v[1] * v[1] + b * w[1] * w[1]],
    ]
}

fn mul2(a: M2, b: M2) -> M2 {
    [
        [a[0][0] * b[0][0] + a[0][1] * b[1][0], a[0][0] * b[0][1] + a[0][1] * b[1][1]],
        [a[1][0] * b[0][0] + a[1][1] * b[1][0], a[1][0] * b[0][1] + a[1][1] * b[1][1]],
    ]
}

fn inv2(a: M2) -> Option<M2> {
    let d = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    (d.abs() > 0.0 && d.is_finite()).then(|| [[a[1][1] / d, -a[0][1] / d], [-a[1][0] / d, a[0][0] / d]])
}

/// The orthogonal matrix (rotation or reflection) closest to `a` in the Frobenius norm: the
/// polar factor. In 2D the nearest rotation is `[[p, −q], [q, p]]/‖(p, q)‖` with
/// `p = a00 + a11`, `q = a10 − a01`, the nearest reflection `[[p, q], [q, −p]]/‖(p, q)‖` with
/// `p = a00 − a11`, `q = a01 + a10`; the polar factor is the nearer of the two.
fn polar2(a: M2) -> M2 {
    let (pr, qr) = (a[0][0] + a[1][1], a[1][0] - a[0][1]);
    let (pf, qf) = (a[0][0] - a[1][1], a[0][1] + a[1][0]);
    let (nr, nf) = ((pr * pr + qr * qr).sqrt(), (pf * pf + qf * qf).sqrt());
    if nr >= nf {
        if nr == 0.0 {
            return [[1.0, 0.0], [0.0, 1.0]];
        }
        [[pr / nr, -qr / nr], [qr / nr, pr / nr]]
    } else {
        [[pf / nf, qf / nf], [qf / nf, -pf / nf]]
    }
}

/// The element form of a merged lobe (module docs): exact weight, mean, u-covariance and
/// s-marginal; τ⁻¹ the smallest eigenvalue of the conditional covariance (at least
/// `min_var / 2`, against round-off), the rest of the conditional folded into `J`.
pub(crate) fn to_element(m: &Moments, origin: [f64; 2], min_var: f64) -> Element {
    let c = &m.cov;
    let suu: S2 = [c[0][0], 0.5 * (c[0][1] + c[1][0]), c[1][1]];
    let d = det2(suu);
    let pu: S2 = [suu[2] / d, -suu[1] / d, suu[0] / d];
    let pu_m: M2 = [[pu[0], pu[1]], [pu[1], pu[2]]];
    let mut j: M2 = [[0.0; 2]; 2];
    for a in 0..2 {
        for b in 0..2 {
            j[a][b] = c[2 + a][0] * pu_m[0][b] + c[2 + a][1] * pu_m[1][b];
        }
    }
    let cab = |a: usize, b: usize| c[2 + a][2 + b] - (j[a][0] * c[0][2 + b] + j[a][1] * c[1][2 + b]);
    let cond: S2 = [cab(0, 0), 0.5 * (cab(0, 1) + cab(1, 0)), cab(1, 1)];
    let var = eig2(cond).0.max(0.5 * min_var);
    let sss = s_marginal(m);
    let target = sqrt2([sss[0] - var, sss[1], sss[2] - var]);
    let l = sqrt2(suu);
    let jn = match inv2(l) {
        Some(linv) => mul2(mul2(target, polar2(mul2(target, mul2(j, l)))), linv),
        None => j,
    };
    Element::from_weight(
        [(m.mean[0] + origin[0]) as f32, (m.mean[1] + origin[1]) as f32],
        [m.mean[2] as f32, m.mean[3] as f32],
        [pu[0] as f32, pu[1] as f32, pu[2] as f32],
        [jn[0][0] as f32, jn[0][1] as f32, jn[1][0] as f32, jn[1][1] as f32],
        (1.0 / var) as f32,
        m.w as f32,
    )
}

/// 16 fixed standard-normal points `z` (a Fibonacci lattice through Box–Muller) as `x`, `y`
/// arrays, with `e^{−|z|²/2}`: the density of the lobe a point was drawn from, up to its
/// normalisation.
struct NormalPoints {
    x: [f32; 16],
    y: [f32; 16],
    own: [f32; 16],
}

fn normal_points() -> &'static NormalPoints {
    static P: std::sync::OnceLock<NormalPoints> = std::sync::OnceLock::new();
    P.get_or_init(|| {
        let mut p = NormalPoints { x: [0.0; 16], y: [0.0; 16], own: [0.0; 16] };
        for i in 0..16 {
            let u1 = (i as f64 + 0.5) / 16.0;
            let u2 = (i as f64 * 0.618_033_988_749_895).fract();
            let r2 = -2.0 * (1.0 - u1).ln();
            let t = std::f64::consts::TAU * u2;
            (p.x[i], p.y[i], p.own[i]) = ((r2.sqrt() * t.cos()) as f32, (r2.sqrt() * t.sin()) as f32, (-0.5 * r2).exp() as f32);
        }
        p
    })
}

/// `∫|w_a N_a + w_b N_b − (w_a + w_b) N_m| ds` over the s-marginals of `a`, `b` and their merge
/// `m`, as `2 E_f[(1 − g/f)⁺]` with 16 fixed points per component. A point `μ_a + L_a z` drawn
/// from `a` has `a`'s density `w_a e^{−|z|²/2} / (2π √det Σ_a)` exactly, so only the other
/// component's and the merge's densities are evaluated: 48 exponentials, in f32 arrays so that
/// the loops vectorise. Each point is formed as its offset from the evaluated lobe's mean (the
/// means' difference in f64, then `L z` in f32), so f32 loses nothing at any σr.
fn merge_l1(a: &Moments, b: &Moments) -> f64 {
    const N: usize = 16;
    let (wm, mm, cm) = merged_s(a, b);
    let (ma, ca) = ([a.mean[2], a.mean[3]], s_marginal(a));
    let (mb, cb) = ([b.mean[2], b.mean[3]], s_marginal(b));
    let (Some(la), Some(lb), Some(lm)) = (Lobe2::new(a.w, ma, ca), Lobe2::new(b.w, mb, cb), Lobe2::new(wm, mm, cm)) else {
        return 0.0;
    };
    let p = normal_points();
    // The unnormalised density `e^{−q/2}` of `lobe` at the points `mu + L z`.
    let density = |lobe: &Lobe2, mu: [f64; 2], l: &M2| {
        let d = [(mu[0] - lobe.mean[0]) as f32, (mu[1] - lobe.mean[1]) as f32];
        let l = l.map(|r| r.map(|v| v as f32));
        let inv = lobe.inv.map(|v| v as f32);
        let mut out = [0.0f32; N];
        for i in 0..N {
            let dx = d[0] + l[0][0] * p.x[i] + l[0][1] * p.y[i];
            let dy = d[1] + l[1][0] * p.x[i] + l[1][1] * p.y[i];
            out[i] = exp_neg_half(inv[0] * dx * dx + 2.0 * inv[1] * dx * dy + inv[2] * dy * dy);
        }
        out
    };
    let mut err = 0.0;
    for (w, mu, c, own, other) in [(a.w, ma, ca, &la, &lb), (b.w, mb, cb, &lb, &la)] {
        let l = sqrt2(c);
        let (e_other, e_merged) = (density(other, mu, &l), density(&lm, mu, &l));
        let (n_own, n_other, n_merged) = (own.norm as f32, other.norm as f32, lm.norm as f32);
        // The terms first (a loop without a carried sum vectorises), then their sum in order.
        let mut terms = [0.0f32; N];
        for i in 0..N {
            let f = n_own * p.own[i] + n_other * e_other[i];
            terms[i] = if f > 0.0 { (1.0 - n_merged * e_merged[i] / f).max(0.0) } else { 0.0 };
        }
        err += 2.0 * w * terms.iter().sum::<f32>() as f64 / N as f64;
    }
    err
}

/// How a coarse level's cells are reduced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LobeRule {
    /// Most lobes a cell keeps.
    pub kmax: usize,
    /// L1 error budget of a cell's merges, relative to the cell's weight.
    pub eps: f64,
    /// Trace floor of the conditional covariance (`2σr²`).
    pub min_var: f64,
}

/// Working arrays of [`reduce_cell`], reused from cell to cell (a row's cells share one).
#[derive(Default)]
struct Scratch {
    logdet: Vec<f64>,
    alive: Vec<bool>,
    cost: Vec<f64>,
    forced: Vec<Forced>,
}

/// A merge made while a cell held more than `kmax` lobes: the error it adds to the cell's
/// budget, or the pair whose error is estimated only when a later decision needs the budget.
// The list is reused from cell to cell, so the pairs stay inline: a box would allocate per merge.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug)]
enum Forced {
    Known(f64),
    Pending(Moments, Moments),
}

/// The L1 error the forced merges spent, summed in merge order (the order, and so the
/// rounding, of adding each as it was made).
fn forced_spent(forced: &[Forced]) -> f64 {
    let mut spent = 0.0;
    for f in forced {
        spent += match f {
            Forced::Known(e) => *e,
            Forced::Pending(a, b) => merge_l1(a, b),
        };
    }
    spent
}

/// Reduces one cell's lobes `ms` (module docs; `ms` is left in an unspecified state) and
/// appends the cell's elements to `out` in a deterministic order.
fn reduce_cell(ms: &mut [Moments], rule: &LobeRule, origin: [f64; 2], out: &mut Vec<Element>, scratch: &mut Scratch) {
    let wcell: f64 = ms.iter().map(|m| m.w).sum();
    let n = ms.len();
    let Scratch { logdet, alive, cost, forced } = scratch;
    forced.clear();
    logdet.clear();
    logdet.extend(ms.iter().map(|m| det2(s_marginal(m)).max(1e-300).ln()));
    alive.clear();
    alive.resize(n, true);
    cost.clear();
    cost.resize(n * n, f64::INFINITY);
    let pair = |ms: &[Moments], logdet: &[f64], i: usize, j: usize| {
        let (w, _, c) = merged_s(&ms[i], &ms[j]);
        0.5 * (w * det2(c).max(1e-300).ln() - ms[i].w * logdet[i] - ms[j].w * logdet[j])
    };
    for i in 0..n {
        for j in i + 1..n {
            cost[i * n + j] = pair(ms, logdet, i, j);
        }
    }
    // `spent` is the error of the merges made so far, once `forced` is empty: until a decision
    // needs it, the forced merges' errors wait there (most cells of grooved and flaked maps stop
    // at their first decision, whose own error exceeds the budget whatever was spent before).
    // Every forced merge comes before every decision (`count` only falls).
    let (mut count, mut spent) = (n, 0.0);
    while count > 1 {
        let (mut bi, mut bj, mut bc) = (0, 0, f64::INFINITY);
        for i in 0..n {
            if !alive[i] {
                continue;
            }
            for j in i + 1..n {
                if alive[j] && cost[i * n + j] < bc {
                    (bi, bj, bc) = (i, j, cost[i * n + j]);
                }
            }
        }
        if !bc.is_finite() {
            break;
        }
        let pw = ms[bi].w + ms[bj].w;
        let budget = rule.eps * wcell;
        if count > rule.kmax {
            // A forced merge: its error counts against the budget of the decisions after it.
            // Runnalls' cost per unit weight below 1e-4 (components within about 0.03σ of each
            // other): the merge's L1 error is negligible.
            forced.push(if bc < 1e-4 * pw { Forced::Known(0.0) } else { Forced::Pending(ms[bi], ms[bj]) });
        } else {
            // A decision. Runnalls' cost per unit weight below 1e-4: negligible error; above 2
            // (components far apart): the merge costs nearly their whole weight.
            let e = if bc < 1e-4 * pw {
                0.0
            } else if bc > 2.0 * pw {
                2.0 * ms[bi].w.min(ms[bj].w)
            } else if forced.is_empty() && spent > budget {
                // The budget is spent already: no error (≥ 0) lets this merge through.
                break;
            } else {
                merge_l1(&ms[bi], &ms[bj])
            };
            // Every error is ≥ 0, so `spent + e ≥ e` (in floating point too): an error beyond
            // the budget on its own stops the cell without the forced merges' errors.
            if e > budget {
                break;
            }
            if !forced.is_empty() {
                spent = forced_spent(forced);
                forced.clear();
            }
            if spent > budget || spent + e > budget {
                break;
            }
            spent += e;
        }
        ms[bi] = combine(&ms[bi], &ms[bj]);
        logdet[bi] = det2(s_marginal(&ms[bi])).max(1e-300).ln();
        alive[bj] = false;
        count -= 1;
        for k in 0..n {
            if alive[k] && k != bi {
                let (a, b) = if k < bi { (k, bi) } else { (bi, k) };
                cost[a * n + b] = pair(ms, logdet, a, b);
            }
        }
    }
    for (m, _) in ms.iter().zip(alive.iter()).filter(|(_, a)| **a) {
        out.push(to_element(m, origin, rule.min_var));
    }
}

/// Builds level k+1 as multi-lobe cells from level k (`cols × rows` cells, both ≥ 2). Rows are
/// reduced in parallel and concatenated in order, so the result does not depend on the thread
/// count.
pub fn build_coarser_lobes(fine: FineCells<'_>, cols: u32, rows: u32, rule: &LobeRule) -> CellLobes {
    let (cc, cr) = coarser_grid(cols, rows);
    let rows_out: Vec<(Vec<Element>, Vec<u32>)> = (0..cr)
        .into_par_iter()
        .map(|bj| {
            let mut els = Vec::with_capacity(cc as usize * 2);
            let mut counts = Vec::with_capacity(cc as usize);
            let (mut ms, mut scratch) = (Vec::new(), Scratch::default());
            for bi in 0..cc {
                ms.clear();
                let first = fine.cell((2 * bj) as usize * cols as usize + (2 * bi) as usize)[0];
                let origin = [first.u[0] as f64, first.u[1] as f64];
                for j in span(bj, cr, rows) {
                    for i in span(bi, cc, cols) {
                        ms.extend(fine.cell(j as usize * cols as usize + i as usize).iter().map(|e| moments(e, origin)));
                    }
                }
                let before = els.len();
                reduce_cell(&mut ms, rule, origin, &mut els, &mut scratch);
                counts.push((els.len() - before) as u32);
            }
            (els, counts)
        })
        .collect();
    let mut out = CellLobes { elements: Vec::new(), offsets: Vec::with_capacity(cc as usize * cr as usize + 1) };
    out.offsets.push(0);
    for (els, counts) in rows_out {
        out.elements.extend(els);
        for c in counts {
            let last = out.offsets[out.offsets.len() - 1];
            out.offsets.push(last + c);
        }
    }
    out
}

/// The s-marginal `(weight, mean, covariance)` of an element: `N(s_i, τ⁻¹ I + J Σh Jᵀ)`, what
/// a footprint much wider than the element sees of it.
fn marginal_of(e: &Element) -> (f64, [f64; 2], S2) {
    let h = e.sigma_h_f64();
    let j = e.jacobian.map(|x| x as f64);
    let v = 1.0 / e.s_prec as f64;
    let q = |a: f64, b: f64, c: f64, d: f64| a * c * h.xx + (a * d + b * c) * h.xy + b * d * h.yy;
    (
        e.weight(),
        [e.s[0] as f64, e.s[1] as f64],
        [v + q(j[0], j[1], j[0], j[1]), q(j[0], j[1], j[2], j[3]), v + q(j[2], j[3], j[2], j[3])],
    )
}

/// A weighted 2D Gaussian ready to evaluate: `w/(2π√det C)`, mean, `C⁻¹`.
#[derive(Clone, Copy, Debug)]
struct Lobe2 {
    norm: f64,
    mean: [f64; 2],
    inv: S2,
}

impl Lobe2 {
    fn new(w: f64, mean: [f64; 2], c: S2) -> Option<Lobe2> {
        let det = det2(c);
        (det > 0.0 && det.is_finite() && w > 0.0).then(|| Lobe2 {
            norm: w / (std::f64::consts::TAU * det.sqrt()),
            mean,
            inv: [c[2] / det, -c[1] / det, c[0] / det],
        })
    }

    /// The squared Mahalanobis distance of `(x, y)` from the mean.
    #[inline(always)]
    fn q(&self, x: f64, y: f64) -> f64 {
        let (dx, dy) = (x - self.mean[0], y - self.mean[1]);
        self.inv[0] * dx * dx + 2.0 * self.inv[1] * dx * dy + self.inv[2] * dy * dy
    }

    /// The weighted density at `x`; 0 beyond 8 standard deviations (where it is below 1e-14 of
    /// the peak).
    #[inline(always)]
    fn at(&self, x: [f64; 2]) -> f64 {
        let q = self.q(x[0], x[1]);
        if q > 64.0 { 0.0 } else { self.norm * (-0.5 * q).exp() }
    }
}

/// Relative L1 distance `∫|f − g| / ∫f` of the s-marginal mixtures `g` (the test lobes) from
/// `f` (the reference lobes), each normalised to weight 1, as `2 E_{s~f}[(1 − g/f)⁺]` with
/// `points` deterministic samples of `f` (stratified over its lobes by weight, an R2 sequence
/// through Box–Muller inside each).
pub fn mixture_l1(reference: &[Element], test: &[Element], points: usize) -> f64 {
    let wf: f64 = reference.iter().map(|e| e.weight()).sum();
    let wg: f64 = test.iter().map(|e| e.weight()).sum();
    if !(wf > 0.0 && wg > 0.0) {
        return 0.0;
    }
    let marg: Vec<(f64, [f64; 2], S2)> = reference.iter().map(marginal_of).collect();
    let f: Vec<Lobe2> = marg.iter().filter_map(|&(w, m, c)| Lobe2::new(w / wf, m, c)).collect();
    let g: Vec<Lobe2> = test.iter().map(marginal_of).filter_map(|(w, m, c)| Lobe2::new(w / wg, m, c)).collect();
    if f.is_empty() {
        return 0.0;
    }
    let roots: Vec<M2> = marg.iter().map(|x| sqrt2(x.2)).collect();
    let mut acc = 0.0;
    let (mut lobe, mut cum) = (0usize, marg[0].0 / wf);
    for n in 0..points {
        let u = (n as f64 + 0.5) / points as f64;
        while u > cum && lobe + 1 < marg.len() {
            lobe += 1;
            cum += marg[lobe].0 / wf;
        }
        // A point of the R2 sequence (Roberts 2018) through Box–Muller.
        let u1 = (0.5 + n as f64 * 0.754_877_666_246_692_7).fract();
        let u2 = (0.5 + n as f64 * 0.569_840_290_998_053_3).fract();
        let r = (-2.0 * (1.0 - u1).max(1e-300).ln()).sqrt();
        let t = std::f64::consts::TAU * u2;
        let z = [r * t.cos(), r * t.sin()];
        let (mu, l) = (marg[lobe].1, roots[lobe]);
        let x = [mu[0] + l[0][0] * z[0] + l[0][1] * z[1], mu[1] + l[1][0] * z[0] + l[1][1] * z[1]];
        let fx: f64 = f.iter().map(|q| q.at(x)).sum();
        let gx: f64 = g.iter().map(|q| q.at(x)).sum();
        if fx > 0.0 {
            acc += (1.0 - gx / fx).max(0.0);
        }
    }
    2.0 * acc / points as f64
}

/// Cells of a `cols × rows` level whose error is measured: at most `max` of them, evenly spread
/// in row-major order (a fixed stride, so the choice depends only on the grid).
pub fn sampled_cells(cols: u32, rows: u32, max: usize) -> Vec<(u32, u32)> {
    let n = cols as usize * rows as usize;
    let take = n.min(max);
    (0..take)
        .map(|i| {
            // Golden-ratio stride over the cells: spreads over rows and columns alike.
            let c = ((i as f64 + 0.5) * n as f64 / take as f64) as usize % n;
            ((c % cols as usize) as u32, (c / cols as usize) as u32)
        })
        .collect()
}

/// The level-`j` cells covered by level-`k` cell index `b` along one axis, where `sizes[m]` is
/// the number of cells of level `m` along that axis (each level halves it, an odd trailing
/// cell joining the last block).
pub fn covered(b: u32, k: usize, j: usize, sizes: &[u32]) -> std::ops::Range<u32> {
    let mut r = b..b + 1;
    for m in (j..k).rev() {
        let (n, fine) = (sizes[m + 1], sizes[m]);
        r = span(r.start, n, fine).start..span(r.end - 1, n, fine).end;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curved(u: [f32; 2], s: [f32; 2], j: [f32; 4], w: f32) -> Element {
        Element::curved(u, s, j, [0.01, 0.01], 0.005, w)
    }

    /// `merge_l1` as first written: every density in f64 through `Lobe2::at` (libm `exp`).
    fn merge_l1_f64(a: &Moments, b: &Moments) -> f64 {
        let (wm, mm, cm) = merged_s(a, b);
        let (ma, ca) = ([a.mean[2], a.mean[3]], s_marginal(a));
        let (mb, cb) = ([b.mean[2], b.mean[3]], s_marginal(b));
        let (la, lb, lm) = (Lobe2::new(a.w, ma, ca).unwrap(), Lobe2::new(b.w, mb, cb).unwrap(), Lobe2::new(wm, mm, cm).unwrap());
        let p = normal_points();
        let mut err = 0.0;
        for (w, mu, c) in [(a.w, ma, ca), (b.w, mb, cb)] {
            let l = sqrt2(c);
            let mut acc = 0.0;
            for i in 0..16 {
                let z = [p.x[i] as f64, p.y[i] as f64];
                let x = [mu[0] + l[0][0] * z[0] + l[0][1] * z[1], mu[1] + l[1][0] * z[0] + l[1][1] * z[1]];
                let f = la.at(x) + lb.at(x);
                if f > 0.0 {
                    acc += (1.0 - lm.at(x) / f).max(0.0);
                }
            }
            err += 2.0 * w * acc / 16.0;
        }
        err
    }

    #[test]
    fn the_f32_merge_error_matches_the_f64_evaluation_from_near_to_disjoint_pairs_and_at_tiny_sigma_r() {
        let mut stream = pnd_testkit::Uniforms::new(7);
        for sigma_r in [0.02f32, 0.005, 1e-5] {
            let origin = [0.5, 0.5];
            for _ in 0..200 {
                let mut r = || stream.next() as f64;
                let s0 = [0.4 * r() as f32 - 0.2, 0.4 * r() as f32 - 0.2];
                let gap = 10.0 * sigma_r * r() as f32;
                let (ua, ub) = ([0.5 + 0.01 * r() as f32, 0.5], [0.5, 0.5 + 0.01 * r() as f32]);
                let j = [r() as f32 - 0.5, 0.0, 0.0, r() as f32 - 0.5];
                let a = moments(&Element::curved(ua, s0, j, [0.01, 0.01], sigma_r, 0.2 + r() as f32), origin);
                let b = moments(
                    &Element::curved(ub, [s0[0] + gap, s0[1] - gap], [0.0; 4], [0.01, 0.01], sigma_r, 0.2 + r() as f32),
                    origin,
                );
                let (fast, exact) = (merge_l1(&a, &b), merge_l1_f64(&a, &b));
                let w = a.w + b.w;
                assert!((fast - exact).abs() <= 1e-5 * w, "σr {sigma_r}, gap {gap}: {fast} against {exact} (pair weight {w})");
            }
        }
    }

    #[test]
    fn a_groove_keeps_its_two_walls_and_a_flat_cell_merges_to_one_lobe() {
        let rule = LobeRule { kmax: 8, eps: 0.03, min_var: 2.0 * 0.005f64.powi(2) };
        let origin = [0.48, 0.48];
        let mut walls: Vec<Moments> = [[0.48, 0.48], [0.52, 0.48], [0.48, 0.52], [0.52, 0.52]]
            .iter()
            .enumerate()
            .map(|(i, &u)| moments(&curved(u, [if i % 2 == 0 { 0.2 } else { -0.2 }, 0.0], [0.0; 4], 0.25), origin))
            .collect();
        let mut out = Vec::new();
        reduce_cell(&mut walls, &rule, origin, &mut out, &mut Scratch::default());
        assert_eq!(out.len(), 2, "{out:?}");
        let mut flat: Vec<Moments> = [[0.48, 0.48], [0.52, 0.48], [0.48, 0.52], [0.52, 0.52]]
            .iter()
            .map(|&u| moments(&curved(u, [0.1, 0.0], [0.0; 4], 0.25), origin))
            .collect();
        out.clear();
        reduce_cell(&mut flat, &rule, origin, &mut out, &mut Scratch::default());
        assert_eq!(out.len(), 1, "{out:?}");
        let w: f64 = out.iter().map(|e| e.weight()).sum();
        assert!((w - 1.0).abs() < 1e-5);
    }

    #[test]
    fn a_merged_lobe_keeps_the_anisotropic_normal_spread_of_its_parts() {
        // Two lobes at the same place, normals apart along s_y only: the merged lobe's
        // s-marginal must stay narrow in s_x (σr) and wide in s_y.
        let origin = [0.5, 0.5];
        let a = moments(&curved([0.5, 0.5], [0.0, 0.03], [0.0; 4], 0.5), origin);
        let b = moments(&curved([0.5, 0.5], [0.0, -0.03], [0.0; 4], 0.5), origin);
        let e = to_element(&combine(&a, &b), origin, 2.0 * 0.005f64.powi(2));
        let (_, _, c) = marginal_of(&e);
        assert!((c[0] - 0.005f64.powi(2)).abs() < 1e-7, "xx {}", c[0]);
        assert!((c[2] - (0.005f64.powi(2) + 0.03f64.powi(2))).abs() < 1e-7, "yy {}", c[2]);
        assert!(e.is_well_formed());
    }

    #[test]
    fn mixture_distance_is_zero_for_equal_mixtures_and_near_two_for_disjoint_ones() {
        let a = [curved([0.5, 0.5], [0.1, 0.0], [0.0; 4], 1.0)];
        let b = [curved([0.5, 0.5], [-0.1, 0.0], [0.0; 4], 1.0)];
        assert!(mixture_l1(&a, &a, 64) < 1e-9);
        assert!(mixture_l1(&a, &b, 64) > 1.99);
    }

    #[test]
    fn covered_cells_compose_the_odd_trailing_blocks() {
        // 7 → 3 → 1 cells: level-2 cell 0 covers all 7 level-0 cells.
        let sizes = [7u32, 3, 1];
        assert_eq!(covered(0, 2, 0, &sizes), 0..7);
        assert_eq!(covered(2, 1, 0, &sizes), 4..7);
        assert_eq!(covered(1, 1, 0, &sizes), 2..4);
    }
}
