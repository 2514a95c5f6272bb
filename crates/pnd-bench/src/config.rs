//! Sizes and budgets of a suite run: full, `--quick`, and the tiny inputs of the CI test.

use pnd_build::generate::Kind;

/// Everything that sets how long a run takes.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// Side of the generated maps of the query and stability groups.
    pub map_size: u32,
    pub kinds: Vec<Kind>,
    /// Footprint standard deviations (level-0 texels) of the query charts.
    pub footprints: Vec<f32>,
    /// Length of each footprint's query list (timing stops earlier once the budget is spent).
    pub max_queries: usize,
    /// Queries (the first of each list, the same for every method) over which elements and
    /// nodes per query are counted.
    pub count_queries: usize,
    /// Seconds of timing per method × footprint cell.
    pub time_budget: f64,
    /// Footprints per cell whose error against `D_ref` is measured.
    pub error_footprints: usize,
    /// Footprints per cell of the stability group.
    pub stability_footprints: usize,
    /// At most this many comparison points per s-axis.
    pub s_side: usize,
    /// Map sides of the baking chart.
    pub bake_sizes: Vec<u32>,
    /// Sub-texel footprints of the stability group (texels).
    pub subtexel: Vec<f32>,
    /// Incidence angles (degrees) of the grazing-angle stability test.
    pub grazing: Vec<f32>,
    /// Footprint across the view direction for the grazing test (texels).
    pub grazing_sigma: f32,
    /// Scene of the image group.
    pub scene: std::path::PathBuf,
    /// Image size of the image group.
    pub image_size: (u32, u32),
    /// Samples per pixel of the timed renders.
    pub image_spps: Vec<u32>,
    /// Samples per pixel of the `pndf` reference.
    pub image_ref_spp: u32,
    pub seed: u64,
}

impl Config {
    /// The full suite: 2048² maps, footprints 1 to 256 texels, bakes 256² to 4096².
    pub fn full() -> Config {
        Config {
            map_size: 2048,
            kinds: vec![Kind::Scratches, Kind::Brushed, Kind::Flakes, Kind::Bumps],
            footprints: vec![1.0, 4.0, 16.0, 64.0, 256.0],
            max_queries: 20_000,
            count_queries: 32,
            time_budget: 0.3,
            error_footprints: 3,
            stability_footprints: 16,
            s_side: 40,
            bake_sizes: vec![256, 512, 1024, 2048, 4096],
            subtexel: vec![0.125, 0.25, 0.5, 1.0],
            grazing: vec![0.0, 60.0, 80.0, 85.0, 89.0],
            grazing_sigma: 2.0,
            scene: std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/demo/demo.ase"),
            image_size: (128, 96),
            image_spps: vec![1, 4, 16, 64],
            image_ref_spp: 128,
            seed: 7,
        }
    }

    /// `--quick`: 512² maps, the same footprints, bakes up to 1024².
    pub fn quick() -> Config {
        Config {
            map_size: 512,
            max_queries: 4000,
            time_budget: 0.1,
            error_footprints: 2,
            stability_footprints: 8,
            s_side: 28,
            bake_sizes: vec![256, 512, 1024],
            image_size: (96, 72),
            image_spps: vec![1, 4, 16],
            image_ref_spp: 64,
            ..Config::full()
        }
    }

    /// Tiny inputs for the CI test: 64² maps, footprints 1 to 16, bakes of 64² and 128².
    pub fn tiny() -> Config {
        Config {
            map_size: 64,
            footprints: vec![1.0, 4.0, 16.0],
            max_queries: 200,
            count_queries: 16,
            time_budget: 0.01,
            error_footprints: 1,
            stability_footprints: 2,
            s_side: 12,
            bake_sizes: vec![64, 128],
            subtexel: vec![0.25, 1.0],
            grazing: vec![0.0, 85.0],
            image_size: (24, 18),
            image_spps: vec![1, 2],
            image_ref_spp: 4,
            ..Config::full()
        }
    }
}
