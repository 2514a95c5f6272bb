//! Sizes and budgets of a suite run: full, `--quick`, and the tiny inputs of the CI test.

use pnd_bake::generate::Kind;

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
    /// The demo scene of the image group (rendered besides one generated quad per kind).
    pub scene: std::path::PathBuf,
    /// Image size of every render of the image group.
    pub image_size: (u32, u32),
    /// Side of the normal maps of the generated image scenes.
    pub image_map_size: u32,
    /// Texels per pixel at the image centre of the generated scenes (across the view).
    pub image_texels_per_pixel: f32,
    /// View angle (degrees from the quad normal) of the generated scenes.
    pub image_view_deg: f32,
    /// Samples per pixel of the timed renders.
    pub image_spps: Vec<u32>,
    /// Samples per pixel of the `classic` reference of each scene.
    pub image_ref_spp: u32,
    /// Kind of the quad of the image stability cases.
    pub image_stability_kind: Kind,
    /// View angles (degrees from the normal) of the grazing image cases.
    pub image_grazing: Vec<f32>,
    /// Texels per pixel of the sub-texel image case.
    pub image_subtexel: f32,
    /// Samples per pixel of `classic` and `pndf` in the image stability cases.
    pub image_stability_spp: u32,
    /// Samples per pixel of the `classic` reference of each image stability case.
    pub image_stability_ref_spp: u32,
    /// Where to write PNGs of each image scene's reference and the longest render of each glinty
    /// model (none: no PNGs).
    pub image_png_dir: Option<std::path::PathBuf>,
    /// The glint group: texels per pixel at the image centre, light radii (0 = point light),
    /// image size, spp of the timed renders, of each reference and of the seed-to-seed tail.
    pub glint_texels_per_pixel: Vec<f32>,
    pub glint_light_radii: Vec<f32>,
    pub glint_image_size: (u32, u32),
    pub glint_pndf_spps: Vec<u32>,
    pub glint_classic_spps: Vec<u32>,
    pub glint_ref_spp: u32,
    pub glint_tail_spp: u32,
    /// Only the glint scenes of these names (`--scenes`); all when `None`.
    pub glint_scenes: Option<Vec<String>>,
    /// The glint group's element step (`--step`); the renderer's default when `None`.
    pub glint_step: Option<f32>,
    /// The glint group's P-NDF level tolerance (`--max-error`); the renderer's default when `None`.
    pub glint_max_error: Option<f32>,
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
            image_map_size: 512,
            image_texels_per_pixel: 2.0,
            image_view_deg: 30.0,
            image_spps: vec![1, 4, 16, 64],
            image_ref_spp: 1024,
            image_stability_kind: Kind::Bumps,
            image_grazing: vec![80.0, 85.0, 89.0],
            image_subtexel: 0.25,
            image_stability_spp: 16,
            image_stability_ref_spp: 1024,
            image_png_dir: None,
            glint_texels_per_pixel: vec![4.0, 16.0, 32.0],
            glint_light_radii: vec![0.2, 0.05, 0.0],
            glint_image_size: (96, 72),
            glint_pndf_spps: vec![1, 4, 16],
            glint_classic_spps: vec![4, 16, 64, 256, 1024],
            glint_ref_spp: 8192,
            glint_tail_spp: 16,
            glint_scenes: None,
            glint_step: None,
            glint_max_error: None,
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
            image_size: (64, 48),
            image_map_size: 256,
            image_spps: vec![1, 4, 16],
            image_ref_spp: 256,
            image_stability_spp: 4,
            image_stability_ref_spp: 256,
            glint_image_size: (48, 36),
            glint_classic_spps: vec![4, 16, 64, 256],
            glint_ref_spp: 2048,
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
            image_map_size: 64,
            image_spps: vec![1, 2],
            image_ref_spp: 32,
            image_stability_spp: 1,
            image_stability_ref_spp: 16,
            glint_texels_per_pixel: vec![16.0],
            glint_light_radii: vec![0.05, 0.0],
            glint_image_size: (16, 12),
            glint_pndf_spps: vec![1, 2],
            glint_classic_spps: vec![2, 8],
            glint_ref_spp: 32,
            glint_tail_spp: 2,
            glint_scenes: None,
            glint_step: None,
            glint_max_error: None,
            ..Config::full()
        }
    }
}
