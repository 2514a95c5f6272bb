//! The candidate list of a pixel's camera-vertex P-NDF, shared by the pixel's camera samples.

use std::rc::Rc;

use glam::Vec2;
use pnd_format::Sym2;
use pnd_query::{Footprint, FootprintNdf};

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
        self.entry = None;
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
        self.entry = Some((material, fp, ndf));
    }
}
