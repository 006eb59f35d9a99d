//! Property-based fuzzing (bounded: a few dozen cases each) of the model description reader, the
//! zip importer and the system-file parser: never a panic, only errors.
//!
//! A long run: `HARPOON_FUZZ_CASES=20000 cargo test --release -p harpoon-bench --test fuzz`.

mod common;

use std::path::{Component, Path};

use harpoon_bench::fmi2::archive::{safe_relative_path, ExtractedFmu};
use harpoon_bench::fmi2::ModelDescription;
use harpoon_bench::system::{parse_connection, SystemFile};
use proptest::prelude::*;

/// 48 cases per property, or `HARPOON_FUZZ_CASES` for a long run.
fn config() -> ProptestConfig {
    let cases =
        match std::env::var("HARPOON_FUZZ_CASES") {
            Ok(v) => v.parse().ok().filter(|&n: &u32| n > 0).unwrap_or_else(|| {
                panic!("HARPOON_FUZZ_CASES = {v:?}: expected a positive integer")
            }),
            Err(_) => 48,
        };
    ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

fn mutate(text: &str, cuts: &[(usize, u8)], truncate: usize) -> String {
    let mut bytes = text.as_bytes().to_vec();
    for &(pos, b) in cuts {
        if !bytes.is_empty() {
            let i = pos % bytes.len();
            bytes[i] = b;
        }
    }
    bytes.truncate(truncate.min(bytes.len()));
    String::from_utf8_lossy(&bytes).into_owned()
}

const SYSTEM: &str = r#"start_time = 0.0
stop_time = 1.0
step_size = 0.005
algorithm = "gauss-seidel"
order = ["a", "b"]
connections = ["a.y -> b.u", "b.x -> a.u"]
record = ["a.x", "b.*"]
[[unit]]
name = "a"
fmu = "a.fmu"
[unit.start]
k = 2.0
label = "z"
[[unit]]
name = "b"
fmu = "${NOPE:-b}.fmu"
[[plot]]
name = "p"
variables = ["a.x"]
"#;

proptest! {
    #![proptest_config(config())]

    #[test]
    fn model_description_reader_never_panics_on_mutations(
        cuts in prop::collection::vec((any::<usize>(), any::<u8>()), 0..8),
        truncate in 0usize..8000,
    ) {
        let xml = common::model_description(&common::Md::default());
        let _ = ModelDescription::parse(&mutate(&xml, &cuts, truncate));
    }

    #[test]
    fn model_description_reader_never_panics_on_junk(s in "\\PC{0,300}") {
        let _ = ModelDescription::parse(&s);
        let wrapped = format!("<fmiModelDescription fmiVersion=\"2.0\" modelName=\"m\" guid=\"g\">{s}</fmiModelDescription>");
        let _ = ModelDescription::parse(&wrapped);
    }

    #[test]
    fn zip_entry_names_never_escape(name in "[a-z./\\\\:]{0,24}") {
        if let Some(p) = safe_relative_path(&name) {
            prop_assert!(!p.is_absolute());
            prop_assert!(p.components().all(|c| matches!(c, Component::Normal(_))));
        }
    }

    #[test]
    fn zip_importer_never_panics(
        bytes in prop::collection::vec(any::<u8>(), 0..512),
        // Distinct names: a zip writer refuses a duplicate entry (the importer's handling of
        // duplicates is covered by the mutations below, which can rename an entry).
        names in prop::collection::btree_set("[a-z.]{1,4}(/[a-z.]{1,4}){0,3}", 1..4),
        cuts in prop::collection::vec((any::<usize>(), any::<u8>()), 0..4),
        truncate in 0usize..4000,
    ) {
        // Random bytes.
        let p = common::scratch().join(format!("fuzz-{}.fmu", std::process::id()));
        std::fs::write(&p, &bytes).unwrap();
        prop_assert!(ExtractedFmu::extract(&p).is_err());
        // A real zip with random names, then mutated.
        let entries: Vec<(&str, Vec<u8>)> = names.iter().map(|n| (n.as_str(), b"data".to_vec())).collect();
        let z = common::write_zip(&format!("fuzz-names-{}.fmu", std::process::id()), &entries);
        if let Ok(ex) = ExtractedFmu::extract(&z) {
            for n in &names {
                let f = ex.path().join(n);
                prop_assert!(f.starts_with(ex.path()));
            }
        }
        let zb = std::fs::read(&z).unwrap();
        let mut m = zb.clone();
        for &(pos, b) in &cuts {
            let i = pos % m.len();
            m[i] = b;
        }
        m.truncate(truncate.min(m.len()));
        std::fs::write(&p, &m).unwrap();
        let _ = ExtractedFmu::extract(&p);
        let _ = harpoon_bench::fmi2::ImportedFmu::open(&p);
    }

    #[test]
    fn system_parser_never_panics(
        cuts in prop::collection::vec((any::<usize>(), any::<u8>()), 0..8),
        truncate in 0usize..1200,
        junk in "\\PC{0,120}",
    ) {
        let _ = SystemFile::parse(&mutate(SYSTEM, &cuts, truncate), Path::new("fuzz.toml"));
        let _ = SystemFile::parse(&junk, Path::new("junk.toml"));
        let _ = parse_connection(&junk);
    }
}

#[test]
fn the_fuzz_seed_system_is_valid() {
    let s = SystemFile::parse(SYSTEM, Path::new("seed.toml")).unwrap();
    assert_eq!(s.units.len(), 2);
    assert_eq!(s.connections.len(), 2);
}
