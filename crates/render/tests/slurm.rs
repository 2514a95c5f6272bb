//! `render farm` on a real Slurm cluster (`../shared/tools/slurm-single-node.sh start`, which
//! `.ci/run` runs when it can): a 2-frame × 4-tile job array of a tiny animated glint scene and
//! its merge job give the single-process images bit for bit; a cancelled tile submitted again by
//! `--resume` alone completes its frame; a foreign part is refused by the merge, naming it, and
//! `--resume` renders only that part again and merges the frames anew.
//!
//! Without a cluster (no `sinfo`, or no node up) the test says so and passes, unless
//! `PND_REQUIRE_SLURM` is set (as `.ci/run` does once the cluster started), when it fails.

mod common;

use std::ffi::OsString;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{IMAGE, assert_same_image, render, render_ok, render_whole, scene_dir, strings};

/// Why Slurm cannot run jobs here, if it cannot.
fn slurm_missing() -> Option<String> {
    let o = match Command::new("sinfo").args(["--noheader", "--format=%T"]).output() {
        Ok(o) => o,
        Err(e) => return Some(format!("cannot run sinfo: {e}")),
    };
    let states = String::from_utf8_lossy(&o.stdout);
    if !o.status.success() {
        return Some(format!("sinfo failed: {}", String::from_utf8_lossy(&o.stderr).trim()));
    }
    let up = states.lines().any(|s| ["idle", "mixed", "allocated", "completing"].iter().any(|u| s.trim().starts_with(u)));
    (!up).then(|| format!("no node is up (sinfo: {:?})", states.trim()))
}

/// Job ids Slurm has queued or running.
fn queued() -> Vec<String> {
    let o = Command::new("squeue").args(["--noheader", "--format=%F"]).output().expect("squeue");
    String::from_utf8_lossy(&o.stdout).lines().map(|l| l.trim().to_string()).collect()
}

/// Waits until none of `jobs` is queued or running.
fn wait_for(jobs: &[String]) {
    let start = Instant::now();
    while queued().iter().any(|j| jobs.contains(j)) {
        if start.elapsed() > Duration::from_secs(300) {
            let q = Command::new("squeue").output().map(|o| String::from_utf8_lossy(&o.stdout).into_owned()).unwrap_or_default();
            panic!("jobs {jobs:?} still queued after 300 s:\n{q}");
        }
        std::thread::sleep(Duration::from_millis(300));
    }
}

/// The farm state `render farm` recorded in `work`.
fn state(work: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(work.join("farm.json")).expect("farm.json");
    serde_json::from_str(&text).expect("farm.json parses")
}

/// The render and merge job ids of the last submission.
fn jobs(st: &serde_json::Value) -> Vec<String> {
    let mut j: Vec<String> = st["render_jobs"].as_array().unwrap().iter().map(|v| v.as_str().unwrap().to_string()).collect();
    j.extend(st["merge_job"].as_str().map(String::from));
    j
}

fn scontrol_or_scancel(program: &str, args: &[&str]) {
    let o = Command::new(program).args(args).output().expect(program);
    assert!(o.status.success(), "{program} {args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

fn assert_frames_match(d: &Path, name: &str) {
    for f in ["0000", "0001"] {
        let n = |s: &str, e: &str| d.join(format!("{s}_{f}.{e}"));
        assert_same_image(&n(name, "png"), &n(name, "exr"), &n("whole", "png"), &n("whole", "exr"));
    }
}

#[test]
fn a_farm_of_two_frames_by_four_tiles_merges_bit_for_bit_and_recovers_from_a_cancelled_tile_and_a_foreign_part() {
    if let Some(why) = slurm_missing() {
        assert!(std::env::var_os("PND_REQUIRE_SLURM").is_none(), "PND_REQUIRE_SLURM is set but Slurm cannot run jobs: {why}");
        eprintln!("skipped: no Slurm cluster here ({why}); `../shared/tools/slurm-single-node.sh start` starts one (root)");
        return;
    }
    let (dir, scene) = scene_dir();
    let d = dir.path();
    render_whole(d, &scene, &[]);
    let farm = |name: &str, extra: &[&str]| {
        let mut args =
            strings(&[&"farm", &scene, &"-o", &d.join(format!("{name}.png")), &"--exr", &d.join(format!("{name}.exr"))]);
        args.extend(IMAGE.iter().chain(&["--frames", "0..1", "--tiles", "4"]).chain(extra).map(OsString::from));
        let out = render(&args);
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(out.status.success(), "render farm: {}{stdout}", String::from_utf8_lossy(&out.stderr));
        eprint!("{stdout}");
        state(&d.join(format!("{name}.farm")))
    };

    // 1. Submitted, run and merged by Slurm: the images of one process.
    let start = Instant::now();
    let st = farm("a", &[]);
    wait_for(&jobs(&st));
    eprintln!("farm a: 8 tasks and the merge in {:.1} s", start.elapsed().as_secs_f64());
    assert_frames_match(d, "a");

    // 2. Submitted held; tile 1 of frame 1 (task 5) cancelled before it ran, the others run; the
    //    merge cannot run (Slurm drops it). --resume submits task 5 alone and a new merge.
    let st = farm("b", &["--hold"]);
    let array = st["render_jobs"][0].as_str().unwrap().to_string();
    scontrol_or_scancel("scancel", &[&format!("{array}_5")]);
    scontrol_or_scancel("scontrol", &["release", &array]);
    wait_for(&jobs(&st));
    let parts = d.join("b.farm/parts");
    assert!(!parts.join("tile0001_0001.exr").exists() && parts.join("tile0002_0001.exr").exists());
    assert!(!d.join("b_0000.png").exists(), "the merge job must not run with a tile missing");
    let st = farm("b", &["--resume"]);
    assert_eq!(st["submitted"], serde_json::json!([5]), "only the cancelled task is submitted again");
    wait_for(&jobs(&st));
    assert_frames_match(d, "b");

    // 3. A part of another seed in place of tile 2 of frame 1: the merge job's command refuses
    //    it, naming it; --resume renders that part again (only it).
    let work = d.join("a.farm");
    let foreign = work.join("parts/tile0002_0001.exr");
    let mut args = strings(&[&scene, &"-o", &work.join("parts/tile0002.exr")]);
    args.extend(
        IMAGE.iter().chain(&["--frames", "1", "--footprint-frame", "0", "--tile", "2/4", "--seed", "1"]).map(OsString::from),
    );
    render_ok(&args);
    let o = Command::new("bash").arg(work.join("merge.sbatch")).output().expect("bash");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.starts_with("error: ") && err.contains(&*foreign.to_string_lossy()), "{err}");
    assert!(err.contains("seed 1, not 0") && err.trim_end().lines().count() == 1, "{err}");
    // Step 1's frames would still match if the resumed merge never ran: only a merge that runs
    // writes them again.
    for f in ["0000", "0001"] {
        for e in ["png", "exr"] {
            std::fs::remove_file(d.join(format!("a_{f}.{e}"))).expect("remove step 1's frame");
        }
    }
    let st = farm("a", &["--resume"]);
    assert_eq!(st["submitted"], serde_json::json!([6]));
    wait_for(&jobs(&st));
    assert_frames_match(d, "a");
    // Nothing is missing any more.
    let mut args = strings(&[&"farm", &scene, &"-o", &d.join("a.png"), &"--exr", &d.join("a.exr")]);
    args.extend(IMAGE.iter().chain(&["--frames", "0..1", "--tiles", "4", "--resume"]).map(OsString::from));
    let o = render(&args);
    assert!(String::from_utf8_lossy(&o.stdout).contains("nothing to submit"), "{}", String::from_utf8_lossy(&o.stdout));
}
