//! Level 0: the curved elements of Yan et al. 2016 (§4.1) on a regular grid over the map.

use pnd_format::Element;
use rayon::prelude::*;

use crate::normal_map::NormalMap;

/// `√(8 ln 2)`: σh = h/√(8 ln 2) makes the Gaussian's full width at half maximum equal to the
/// step h (Yan et al. 2016, §4.1).
pub const FWHM_PER_SIGMA: f32 = 2.354_82;

/// The level-0 sampling grid: `cols × rows` elements at UV spacing `spacing` per axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    pub cols: u32,
    pub rows: u32,
    /// Element spacing in UV units per axis (`1/cols`, `1/rows`).
    pub spacing: [f32; 2],
}

impl Grid {
    /// Grid for step `h` texels on a `width × height` map: `cols = max(1, round(width/h))`,
    /// likewise rows, so the elements tile the UV square exactly; when `h` divides the size the
    /// spacing is exactly `h/width`.
    pub fn for_step(width: u32, height: u32, h: f32) -> Grid {
        let cols = ((width as f64 / h as f64).round() as u32).max(1);
        let rows = ((height as f64 / h as f64).round() as u32).max(1);
        Grid { cols, rows, spacing: [1.0 / cols as f32, 1.0 / rows as f32] }
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        self.cols as usize * self.rows as usize
    }

    /// True for an empty grid.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Centre of grid point `(i, j)`: `u = ((i + 0.5)/cols, (j + 0.5)/rows)`.
    pub fn point(&self, i: u32, j: u32) -> [f32; 2] {
        [((i as f64 + 0.5) / self.cols as f64) as f32, ((j as f64 + 0.5) / self.rows as f64) as f32]
    }
}

/// The Jacobian `J = ds/du` at `u` by central differences of the bilinear field at `±h/2` per
/// axis (`h` = grid spacing in UV units): `∂s/∂u_x ≈ (s(u + h/2·x̂) − s(u − h/2·x̂))/h`. At step 1
/// on texel centres this is the classic `(s[i+1] − s[i−1])/2` per texel; below one texel it
/// is the exact slope of the bilinear cell. Row-major `[dsx/du, dsx/dv, dsy/du, dsy/dv]`.
pub fn jacobian(map: &NormalMap, u: [f32; 2], spacing: [f32; 2]) -> [f32; 4] {
    let (hx, hy) = (spacing[0] * 0.5, spacing[1] * 0.5);
    let xp = map.s_at([u[0] + hx, u[1]]);
    let xm = map.s_at([u[0] - hx, u[1]]);
    let yp = map.s_at([u[0], u[1] + hy]);
    let ym = map.s_at([u[0], u[1] - hy]);
    [(xp[0] - xm[0]) / spacing[0], (yp[0] - ym[0]) / spacing[1], (xp[1] - xm[1]) / spacing[0], (yp[1] - ym[1]) / spacing[1]]
}

/// The level-0 element at grid index `g` (row-major): `Element::curved(u, s(u), J(u),
/// σh = spacing/√(8 ln 2), σr, weight = spacing_u·spacing_v)`, so the weights sum to 1.
pub fn level0_element(map: &NormalMap, grid: &Grid, sigma_r: f32, g: usize) -> Element {
    let sigma_h = [grid.spacing[0] / FWHM_PER_SIGMA, grid.spacing[1] / FWHM_PER_SIGMA];
    let weight = grid.spacing[0] * grid.spacing[1];
    let (i, j) = ((g % grid.cols as usize) as u32, (g / grid.cols as usize) as u32);
    let u = grid.point(i, j);
    Element::curved(u, map.s_at(u), jacobian(map, u, grid.spacing), sigma_h, sigma_r, weight)
}

/// Writes the level-0 elements into `out` with `out[k] = element at grid index order[k]`
/// (`order` = `None` for row-major grid order), in parallel. `done` is called with the number
/// of elements finished after each chunk (for progress bars).
pub fn build_level0(
    map: &NormalMap,
    grid: &Grid,
    sigma_r: f32,
    order: Option<&[u32]>,
    out: &mut [Element],
    done: &(dyn Fn(u64) + Sync),
) {
    const CHUNK: usize = 4096;
    out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, chunk)| {
        for (k, e) in chunk.iter_mut().enumerate() {
            let pos = c * CHUNK + k;
            let g = order.map_or(pos, |o| o[pos] as usize);
            *e = level0_element(map, grid, sigma_r, g);
        }
        done(chunk.len() as u64);
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobian_of_a_linear_field_is_its_slope() {
        // s_x = 0.01·col, s_y = −0.02·row: slope per UV unit = 0.01·width, −0.02·height,
        // exact away from the wrap seam.
        let map = NormalMap::from_fn(32, 16, |c, r| {
            let (sx, sy) = (0.01 * c as f32, -0.02 * r as f32);
            [sx, sy, (1.0 - sx * sx - sy * sy).sqrt()]
        });
        let grid = Grid::for_step(32, 16, 1.0);
        let u = grid.point(10, 7);
        let j = jacobian(&map, u, grid.spacing);
        // from_fn normalises, so the stored s deviates slightly from the raw slope; compare
        // with the finite difference of the stored texels.
        let dx = (map.texel(11, 7)[0] - map.texel(9, 7)[0]) / 2.0 * 32.0;
        let dy = (map.texel(10, 8)[1] - map.texel(10, 6)[1]) / 2.0 * 16.0;
        assert!((j[0] - dx).abs() < 1e-3 * dx.abs().max(1.0), "{} vs {dx}", j[0]);
        assert!((j[3] - dy).abs() < 1e-3 * dy.abs().max(1.0), "{} vs {dy}", j[3]);
        assert!((j[0] - 0.32).abs() < 0.02 && (j[3] + 0.32).abs() < 0.02);
    }

    #[test]
    fn level0_weights_sum_to_one_and_elements_are_well_formed_at_half_step() {
        let map = NormalMap::from_fn(16, 24, |c, r| [((c * 7 + r * 3) % 5) as f32 * 0.05, (r % 4) as f32 * 0.03, 1.0]);
        let grid = Grid::for_step(16, 24, 0.5);
        assert_eq!((grid.cols, grid.rows), (32, 48));
        let mut out = vec![Element::default(); grid.len()];
        build_level0(&map, &grid, 0.005, None, &mut out, &|_| {});
        let total: f64 = out.iter().map(|e| e.weight()).sum();
        assert!((total - 1.0).abs() < 1e-4, "total weight {total}");
        assert!(out.iter().all(|e| e.is_well_formed()));
        // Half-texel grid: point 0 sits a quarter texel right of the left edge.
        assert!((out[0].u[0] - 0.25 / 16.0).abs() < 1e-7);
    }

    #[test]
    fn wrap_mode_decides_the_jacobian_at_the_edge() {
        use pnd_format::WrapMode;
        // s_x ramps 0, 0.01, …, 0.07 along x: repeat sees the jump 0.07 → 0 across the seam.
        let ramp = NormalMap::from_fn(8, 4, |c, _| [0.01 * c as f32, 0.0, 1.0]);
        let grid = Grid::for_step(8, 4, 1.0);
        let u = grid.point(0, 1);
        let rep = jacobian(&ramp.clone().with_wrap(WrapMode::Repeat), u, grid.spacing);
        let clamp = jacobian(&ramp.with_wrap(WrapMode::Clamp), u, grid.spacing);
        // Clamp: (s[1] − s[0]) / 2 per texel = 0.005·8 per UV unit; repeat: (s[1] − s[7]) / 2.
        assert!((clamp[0] - 0.04).abs() < 1e-3, "{}", clamp[0]);
        assert!(rep[0] < -0.2, "{}", rep[0]);
    }

    #[test]
    fn steps_that_do_not_divide_the_size_still_tile_the_square() {
        let g = Grid::for_step(10, 7, 3.0);
        assert_eq!((g.cols, g.rows), (3, 2));
        assert!((g.point(2, 1)[0] - 2.5 / 3.0).abs() < 1e-7 && (g.point(2, 1)[1] - 0.75).abs() < 1e-7);
        let map = NormalMap::from_fn(10, 7, |_, _| [0.0, 0.0, 1.0]);
        let mut out = vec![Element::default(); g.len()];
        build_level0(&map, &g, 0.01, None, &mut out, &|_| {});
        let total: f64 = out.iter().map(|e| e.weight()).sum();
        assert!((total - 1.0).abs() < 1e-5, "{total}");
    }
}
