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
    // Every output carries its provenance.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("s1/sweep.json")).unwrap()).unwrap();
    let p = &json["provenance"];
    assert_eq!(p["system"], "flip180.toml");
    assert_eq!(p["system_sha256"].as_str().unwrap().len(), 64);
    assert_eq!(
        (p["samples"].as_u64(), p["seed"].as_u64()),
        (Some(6), Some(2026))
    );
    assert_eq!(p["shard"], serde_json::json!([1, 2]));
    assert!(p["fmus"]["plant"].as_str().unwrap().starts_with('{'));
    assert_eq!(json["complete"], true);
    let table = std::fs::read_to_string(d.join("s1/table.txt")).unwrap();
    assert!(
        table.contains("shard 1/2") && table.contains("seed 2026"),
        "{table}"
    );

    let refused = |inputs: &[String], want: &[&str]| {
        let mut args = vec!["merge".to_string()];
        args.extend(inputs.iter().cloned());
        args.extend(["--out".to_string(), dir("bad")]);
        let out = Command::new(common::bench_bin())
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(4), "{args:?}: {err}");
        for w in want {
            assert!(err.contains(w), "{args:?}: {err}");
        }
    };
    // The same shard twice.
    refused(&[dir("s1"), dir("s1")], &["s1", "shard 1/2 is given twice"]);
    // Another system (flip120), the same shard layout.
    let other = Path::new(env!("CARGO_MANIFEST_DIR")).join("../systems/flip120.toml");
    sweep(
        &[
            "sweep",
            other.to_str().unwrap(),
            "--samples",
            "6",
            "--shard",
            "2/2",
            "--out",
            &dir("o2"),
        ],
        &fmu_dir,
    );
    refused(&[dir("s1"), dir("o2")], &["o2", "system file (SHA-256)"]);
    // Another sample count.
    sweep(
        &[
            "sweep",
            s,
            "--samples",
            "8",
            "--shard",
            "2/2",
            "--out",
            &dir("n8"),
        ],
        &fmu_dir,
    );
    refused(&[dir("s1"), dir("n8")], &["n8", "number of samples"]);
    // A whole sweep is not a shard.
    refused(&[dir("all"), dir("s1")], &["all", "not a shard"]);
    // A gap: a row removed from a shard's samples.csv.
    let gap = d.join("gap");
    std::fs::create_dir_all(&gap).unwrap();
    std::fs::copy(d.join("s2/sweep.json"), gap.join("sweep.json")).unwrap();
    let rows = std::fs::read_to_string(d.join("s2/samples.csv")).unwrap();
    let kept: Vec<&str> = rows
        .lines()
        .enumerate()
        .filter(|(i, _)| *i != 2)
        .map(|(_, l)| l)
        .collect();
    std::fs::write(gap.join("samples.csv"), kept.join("\n") + "\n").unwrap();
    refused(
        &[dir("s1"), dir("gap")],
        &["gap", "sample 3 is missing in shard 2/2"],
    );
    // Not a sweep output at all.
    refused(
        &[dir("s1"), d.to_str().unwrap().to_string()],
        &["no readable sweep.json"],
    );
    // A lone shard merges, marked incomplete.
    let out = Command::new(common::bench_bin())
        .args(["merge", &dir("s1"), "--out", &dir("lone")])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr)
        .contains("INCOMPLETE merge: shards 2 of 2 are missing"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("lone/sweep.json")).unwrap()).unwrap();
    assert_eq!(json["complete"], false);
    assert!(std::fs::read_to_string(d.join("lone/table.txt"))
        .unwrap()
        .starts_with("INCOMPLETE"));
}
