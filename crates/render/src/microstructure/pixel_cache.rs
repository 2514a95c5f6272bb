//! The candidate list of a pixel's camera-vertex P-NDF, shared by the pixel's camera samples.

use std::rc::Rc;

use glam::Vec2;
use pnd_format::Sym2;
use pnd_query::{Footprint, FootprintNdf};

use crate::ndf::recycle;

/// Relative tolerance of [`PixelNdfCache`]: a camera vertex reuses the pixel's candidate list
/// when its footprint centre is within this Mahalanobis distance of the stored one (in the stored
/// footprint's covariance) and every covariance entry within this fraction of the stored trace. The
/// footprints of one pixel's camera samples are the pixel's footprint by construction
/// (`Microstructure::footprint` moves each centre back to the pixel centre), so on a plane they
/// agree to rounding and on curved surfaces to second order in the pixel offset.
pub const PIXEL_REUSE_TOLERANCE: f32 = 0.05;

/// The candidate list of one pixel's camera-vertex P-NDF, shared by the pixel's samples
/// (`--no-pndf-pixel-reuse` turns it off). Reset per pixel, so images do not depend on the order
/// in which threads take pixels.
#[derive(Debug, Default)]
pub struct PixelNdfCache {
    entry: Option<(u32, Footprint, Rc<FootprintNdf>)>,
    /// Candidate lists gathered (one traversal each) and reused.
    pub gathered: u64,
    pub reused: u64,
}

impl PixelNdfCache {
    /// Forgets the stored list (the next pixel starts afresh); the counts are kept.
    pub fn clear(&mut self) {
        if let Some((_, _, ndf)) = self.entry.take() {
            recycle(ndf);
        }
    }

    /// The stored list when `material` and `fp` match it within [`PIXEL_REUSE_TOLERANCE`] (the
    /// map is `width × height` texels).
    pub(crate) fn lookup(&mut self, material: u32, fp: &Footprint, width: u32, height: u32) -> Option<Rc<FootprintNdf>> {
        let (m, stored, ndf) = self.entry.as_ref()?;
        if *m != material {
            return None;
        }
        let (w, h) = (width as f32, height as f32);
        let tex = |c: [f32; 3]| Sym2::from_array(c).uv_to_texels(w, h);
        let (a, b) = (tex(stored.cov), tex(fp.cov));
        let trace = a.xx + a.yy;
        let det = a.det();
        // Mahalanobis distance of the centres in the stored footprint: dᵀ Σ⁻¹ d by the adjugate.
        let d = (fp.center - stored.center) * Vec2::new(w, h);
        let m2 = a.adjugate_form(d.x, d.y) / det;
        let tol = PIXEL_REUSE_TOLERANCE;
        let close =
            det > 0.0 && m2 <= tol * tol && a.to_array().iter().zip(&b.to_array()).all(|(x, y)| (x - y).abs() <= tol * trace);
        let hit = close.then(|| Rc::clone(ndf));
        self.reused += hit.is_some() as u64;
        hit
    }

    pub(crate) fn store(&mut self, material: u32, fp: Footprint, ndf: Rc<FootprintNdf>) {
        self.gathered += 1;
        if let Some((_, _, old)) = self.entry.replace((material, fp, ndf)) {
            recycle(old);
        }
    }
}

/// The candidate-list caches of one worker: the current pixel's camera-vertex list and the
/// indirect vertices' lists.
#[derive(Debug, Default)]
pub struct NdfCaches {
    pub pixel: PixelNdfCache,
    pub indirect: IndirectNdfCache,
}

/// Slots of [`IndirectNdfCache`] (direct-mapped by key).
const INDIRECT_SLOTS: usize = 1024;

/// Candidate lists of indirect vertices (after a bounce), shared by every vertex whose footprint
/// snaps to the same key. An indirect vertex's footprint is made isotropic at its major axis
/// (the path's previous lobe blurs it at least that much), its standard deviation rounded to an
/// octave and its centre to that standard deviation on the texture: [`IndirectKey::snap`]. A
/// list is a pure function of its key, so whether a lookup finds it or gathers it again does
/// not change the image, whatever the order in which threads take pixels. The cache persists
/// across the pixels a worker renders.
#[derive(Debug)]
pub struct IndirectNdfCache {
    slots: Vec<Option<(IndirectKey, Rc<FootprintNdf>)>>,
    /// Lists gathered and reused.
    pub gathered: u64,
    pub reused: u64,
}

impl Default for IndirectNdfCache {
    fn default() -> Self {
        IndirectNdfCache { slots: vec![None; INDIRECT_SLOTS], gathered: 0, reused: 0 }
    }
}

/// A snapped indirect footprint: material, size class (octaves of σ in texels) and centre cell
/// (the snapped σ).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct IndirectKey {
    material: u32,
    size: i32,
    cell: [i64; 2],
}

impl IndirectKey {
    /// The key of an isotropic footprint of standard deviation `sigma` texels centred at `center`
    /// (UV, already reduced to one period when the map repeats) on a `width × height` map, and
    /// the footprint it stands for.
    ///
    /// The vertex reads a level `INDIRECT_LEVEL_BIAS` = 2 octaves coarser than its footprint
    /// calls for, whose cells are twice the snapped σ wide: its P-NDF resolves positions no finer
    /// than that, so σ is rounded to an octave (one size class per level) and the centre to σ,
    /// half a cell. (Half octaves and half of σ gathered 2.3 times as many lists on the close-up
    /// demo for the same error against a classic reference, docs/glints.md.)
    pub fn snap(material: u32, center: Vec2, sigma: f32, width: u32, height: u32) -> Option<(IndirectKey, Footprint)> {
        if !(sigma.is_finite() && sigma > 0.0 && center.is_finite()) {
            return None;
        }
        let size = sigma.log2().round().clamp(-64.0, 64.0) as i32;
        let s = (size as f32).exp2();
        let step = s;
        let (w, h) = (width as f32, height as f32);
        let cell = [((center.x * w) / step).round() as i64, ((center.y * h) / step).round() as i64];
        let c = Vec2::new(cell[0] as f32 * step / w, cell[1] as f32 * step / h);
        let (su, sv) = (s / w, s / h);
        Some((IndirectKey { material, size, cell }, Footprint { center: c, cov: [su * su, 0.0, sv * sv] }))
    }

    fn slot(&self) -> usize {
        let mut x = (self.material as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
            ^ (self.size as i64 as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f)
            ^ (self.cell[0] as u64).wrapping_mul(0x1656_67b1_9e37_79f9)
            ^ (self.cell[1] as u64).wrapping_mul(0x27d4_eb2f_1656_67c5);
        x ^= x >> 29;
        (x as usize) % INDIRECT_SLOTS
    }
}

impl IndirectNdfCache {
    pub(crate) fn lookup(&mut self, key: &IndirectKey) -> Option<Rc<FootprintNdf>> {
        let hit = match &self.slots[key.slot()] {
            Some((k, ndf)) if k == key => Some(Rc::clone(ndf)),
            _ => None,
        };
        self.reused += hit.is_some() as u64;
        hit
    }

    pub(crate) fn store(&mut self, key: IndirectKey, ndf: Rc<FootprintNdf>) {
        self.gathered += 1;
        let slot = key.slot();
        if let Some((_, old)) = self.slots[slot].replace((key, ndf)) {
            recycle(old);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The snapped footprint stands within an octave and half a snapped σ of the footprint it
    /// replaces, and every footprint of one key snaps to the same list.
    #[test]
    fn a_snapped_footprint_is_within_an_octave_and_half_its_sigma_of_the_footprint() {
        let (w, h) = (512u32, 256u32);
        let mut stream = pnd_testkit::Uniforms::new(17);
        let mut u = || stream.next();
        for _ in 0..10_000 {
            let sigma = (12.0 * u() - 4.0).exp2();
            let center = Vec2::new(u(), u());
            let (key, fp) = IndirectKey::snap(3, center, sigma, w, h).expect("a finite footprint snaps");
            let s = fp.cov[0].sqrt() * w as f32;
            assert!((fp.cov[2].sqrt() * h as f32 - s).abs() <= 1e-4 * s, "isotropic in texels");
            assert!(s >= sigma / 2f32.sqrt() * (1.0 - 1e-5) && s <= sigma * 2f32.sqrt() * (1.0 + 1e-5), "σ {sigma} → {s}");
            let off = (fp.center - center) * Vec2::new(w as f32, h as f32);
            assert!(off.abs().max_element() <= 0.5 * s * (1.0 + 1e-4) + 1e-4, "centre moved {off} texels at σ {s}");
            // A point of the same cell and size class has the same key and footprint.
            let again = fp.center + (center - fp.center) * 0.5;
            assert_eq!(IndirectKey::snap(3, again, s, w, h), Some((key, fp)));
        }
        assert_eq!(IndirectKey::snap(3, Vec2::ZERO, f32::NAN, w, h), None);
        assert_eq!(IndirectKey::snap(3, Vec2::NAN, 1.0, w, h), None);
    }
}
