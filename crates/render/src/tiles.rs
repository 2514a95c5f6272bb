//! Work units of a frame (docs/farm.md): a [`Tile`] is one of `N` horizontal bands of rows, a
//! [`SampleRange`] a run of sample indices of a pixel pattern stratified for a total count.
//! Every pixel and every sample is rendered exactly as in a whole-frame render, so parts merge
//! into the single-process image bit for bit ([`crate::sum`]).

use std::ops::Range;

/// Why a tile or sample range is not valid for an image.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum WorkError {
    #[error("tile {index}/{count}: the index must be below the count")]
    TileIndex { index: u32, count: u32 },
    #[error("{count} tiles for {height} rows: a tile is at least one row (use at most {height} tiles)")]
    TooManyTiles { count: u32, height: u32 },
    #[error("samples {first}..{end} do not fit in --spp-total {total}")]
    Samples { first: u64, end: u64, total: u32 },
}

/// Tile `index` of `count` (0-based, `render --tile I/N`): the band of rows
/// `⌊index·H/count⌋ .. ⌊(index+1)·H/count⌋` of an image `H` rows high, full width. The bands
/// cover the image exactly once, in order, and differ in height by at most one row.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
pub struct Tile {
    pub index: u32,
    pub count: u32,
}

impl Tile {
    /// The whole image as one tile.
    pub const WHOLE: Tile = Tile { index: 0, count: 1 };

    /// Tile `index` of `count`, checked against an image `height` rows high.
    pub fn new(index: u32, count: u32, height: u32) -> Result<Tile, WorkError> {
        if index >= count {
            return Err(WorkError::TileIndex { index, count });
        }
        if count > height {
            return Err(WorkError::TooManyTiles { count, height });
        }
        Ok(Tile { index, count })
    }

    /// The rows of this tile in an image `height` rows high.
    pub fn rows(&self, height: u32) -> Range<u32> {
        let at = |i: u32| (i as u64 * height as u64 / self.count.max(1) as u64) as u32;
        at(self.index)..at(self.index + 1)
    }
}

impl std::fmt::Display for Tile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Which camera samples of each pixel a render takes: indices `first .. first + count` of a
/// pixel pattern stratified for `total` samples (`--spp-offset`, `--spp`, `--spp-total`). The
/// jittered pattern places sample `i` in a stratum chosen from `i` and the total, so every pass
/// of one image must be rendered with the image's total; sample `i` of a pass is then sample `i`
/// of the single-process render.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SampleRange {
    pub first: u32,
    pub count: u32,
    pub total: u32,
}

impl SampleRange {
    /// All `spp` samples of a `spp`-sample image.
    pub fn all(spp: u32) -> SampleRange {
        SampleRange { first: 0, count: spp, total: spp }
    }

    /// Samples `first .. first + count` of a `total`-sample pattern (`total` defaults to
    /// `first + count`).
    pub fn new(first: u32, count: u32, total: Option<u32>) -> Result<SampleRange, WorkError> {
        let end = first as u64 + count as u64;
        let total = match total {
            Some(t) => t,
            None => u32::try_from(end).map_err(|_| WorkError::Samples { first: first as u64, end, total: u32::MAX })?,
        };
        if end > total as u64 {
            return Err(WorkError::Samples { first: first as u64, end, total });
        }
        Ok(SampleRange { first, count, total })
    }

    /// One past the last sample index (saturating: a range read from a file may not fit).
    pub fn end(&self) -> u32 {
        self.first.saturating_add(self.count)
    }

    /// The sample indices.
    pub fn indices(&self) -> Range<u32> {
        self.first..self.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_are_bands_that_cover_every_row_once() {
        for (h, n) in [(24, 4), (7, 3), (1, 1), (480, 7), (5, 5)] {
            let mut next = 0;
            for i in 0..n {
                let r = Tile::new(i, n, h).unwrap().rows(h);
                assert_eq!(r.start, next);
                assert!(r.len() as u32 >= h / n && r.len() as u32 <= h.div_ceil(n), "{h} rows, tile {i}/{n}: {r:?}");
                next = r.end;
            }
            assert_eq!(next, h);
        }
        assert_eq!(Tile::new(1, 4, 24).unwrap().rows(24), 6..12);
        assert_eq!(Tile::new(4, 4, 24), Err(WorkError::TileIndex { index: 4, count: 4 }));
        assert_eq!(Tile::new(0, 9, 8), Err(WorkError::TooManyTiles { count: 9, height: 8 }));
    }

    #[test]
    fn sample_ranges_fit_in_their_total() {
        assert_eq!(SampleRange::new(8, 8, None), Ok(SampleRange { first: 8, count: 8, total: 16 }));
        assert_eq!(SampleRange::new(0, 8, Some(16)).unwrap().indices(), 0..8);
        assert!(SampleRange::new(8, 9, Some(16)).is_err());
        assert!(SampleRange::new(u32::MAX, 2, None).is_err());
    }
}
