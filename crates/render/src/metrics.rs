//! Image metrics, one definition each, for the tests, `pnd-bench` and the measurements in the
//! docs: luminance, RMSE, relative L1 distance and firefly counts.

use glam::Vec3;

use crate::film::Film;

/// Rec. 709 luminance of linear RGB.
#[inline]
pub fn luminance(c: Vec3) -> f32 {
    c.dot(Vec3::new(0.2126, 0.7152, 0.0722))
}

/// Mean luminance of a film.
pub fn mean_luminance(film: &Film) -> f64 {
    luminance(film.mean()) as f64
}

/// Root mean square of the per-channel difference of `a` and `b` over every channel of every
/// pixel (linear radiance).
pub fn rmse(a: &Film, b: &Film) -> f64 {
    let sum: f64 = a.pixels.iter().zip(&b.pixels).map(|(p, q)| (*p - *q).length_squared() as f64).sum();
    (sum / (3 * a.pixels.len().max(1)) as f64).sqrt()
}

/// Relative L1 distance `Σ|x − r| / Σ r` of values `x` against reference values `r` (NaN when
/// the reference sums to zero).
pub fn relative_l1(x: &[f64], reference: &[f64]) -> f64 {
    let num: f64 = x.iter().zip(reference).map(|(a, b)| (a - b).abs()).sum();
    let den: f64 = reference.iter().sum();
    if den > 0.0 { num / den } else { f64::NAN }
}

/// Fireflies: pixels whose luminance exceeds 10× the median luminance of their 5×5 neighbourhood
/// (clipped at the borders), counting only pixels above a floor of 1e-3 of the image's mean
/// luminance so that noise in black regions does not count.
pub fn fireflies(film: &Film) -> u64 {
    let (w, h) = (film.width as i64, film.height as i64);
    let lum: Vec<f32> = film.pixels.iter().map(|&p| luminance(p)).collect();
    let floor = 1e-3 * lum.iter().sum::<f32>() / lum.len().max(1) as f32;
    let mut count = 0;
    let mut win = Vec::with_capacity(25);
    for y in 0..h {
        for x in 0..w {
            win.clear();
            for dy in -2..=2 {
                for dx in -2..=2 {
                    let (xx, yy) = (x + dx, y + dy);
                    if xx >= 0 && yy >= 0 && xx < w && yy < h {
                        win.push(lum[(yy * w + xx) as usize]);
                    }
                }
            }
            win.sort_by(f32::total_cmp);
            let median = win[win.len() / 2];
            let v = lum[(y * w + x) as usize];
            if v > floor && v > 10.0 * median {
                count += 1;
            }
        }
    }
    count
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lone_bright_pixel_is_a_firefly_and_a_bright_block_is_not() {
        let mut f = Film { width: 9, height: 9, pixels: vec![Vec3::splat(0.1); 81] };
        assert_eq!(fireflies(&f), 0);
        f.pixels[40] = Vec3::splat(5.0);
        assert_eq!(fireflies(&f), 1);
        for y in 0..9 {
            for x in 0..5 {
                f.pixels[y * 9 + x] = Vec3::splat(5.0);
            }
        }
        assert_eq!(fireflies(&f), 0);
        let g = Film { width: 9, height: 9, pixels: vec![Vec3::splat(0.3); 81] };
        assert!((rmse(&f, &f)).abs() < 1e-12 && rmse(&g, &Film { pixels: vec![Vec3::splat(0.1); 81], ..g.clone() }) > 0.19);
        assert_eq!(relative_l1(&[1.0, 2.0], &[1.0, 1.0]), 0.5);
    }
}
