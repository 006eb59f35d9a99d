//! Sweeps: deterministic per-sample seeds, shards merged equal the single-machine run.

mod common;

use std::path::Path;
use std::process::Command;

use bench::sweep::{sample_seed, Shard};

#[test]
fn shards_parse_and_seeds_do_not_depend_on_sharding() {
    assert_eq!("2/5".parse::<Shard>().unwrap(), Shard { k: 2, n: 5 });
    for bad in ["0/2", "3/2", "1/0", "x", "1-2"] {
        assert!(bad.parse::<Shard>().is_err(), "{bad}");
    }
    assert_eq!(sample_seed(7, 3), sample_seed(7, 3));
    assert_ne!(sample_seed(7, 3), sample_seed(7, 4));
    assert_ne!(sample_seed(7, 3), sample_seed(8, 3));
}

fn sweep(args: &[&str], fmu_dir: &Path) -> String {
    let out = Command::new(common::bench_bin())
        .args(args)
        .env("HARPOON_FMU_DIR", fmu_dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn merged_shards_equal_the_single_machine_sweep() {
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let system = Path::new(env!("CARGO_MANIFEST_DIR")).join("../systems/flip180.toml");
    let s = system.to_str().unwrap();
    let d = common::scratch().join("sweep");
    let dir = |n: &str| d.join(n).to_str().unwrap().to_string();
    let table = sweep(
        &["sweep", s, "--samples", "6", "--out", &dir("all")],
        &fmu_dir,
    );
    assert!(table.contains("samples 6"), "{table}");
    sweep(
        &[
            "sweep",
            s,
            "--samples",
            "6",
            "--shard",
            "1/2",
            "--out",
            &dir("s1"),
        ],
        &fmu_dir,
    );
    sweep(
        &[
            "sweep",
            s,
            "--samples",
            "6",
            "--shard",
            "2/2",
            "--out",
            &dir("s2"),
            "--jobs",
            "1",
        ],
        &fmu_dir,
    );
    let merged = sweep(
        &["merge", &dir("s2"), &dir("s1"), "--out", &dir("merged")],
        &fmu_dir,
    );
    assert_eq!(merged, table);
    for f in ["samples.csv", "sweep.json", "table.txt"] {
        let a = std::fs::read(d.join("all").join(f)).unwrap();
        let b = std::fs::read(d.join("merged").join(f)).unwrap();
        assert_eq!(
            a, b,
            "{f} differs between the single run and the merged shards"
        );
    }
    assert!(d.join("merged/t_fire.png").is_file() && d.join("merged/gear_hit_angle.png").is_file());
    // Overlapping shards are refused.
    let out = Command::new(common::bench_bin())
        .args(["merge", &dir("s1"), &dir("s1"), "--out", &dir("bad")])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(4));
    assert!(String::from_utf8_lossy(&out.stderr).contains("appears twice"));
}
