//! The columnar store of a run (what a large run and a large merge hold instead of every
//! record): the summary, samples.csv and the samples' typed columns from a store, with every
//! metric in memory or with most of them spilled to disk, are those of the run's records,
//! on a study with noise replicates, two controllers and specs, and on a Saltelli design
//! (its Sobol indices read spilled columns); through the binary, a run and a merge that
//! spill (`AFSMC_SPILL_ABOVE=0`) write the same files as those that do not, and leave no
//! spill folder behind.

use afsmc::mc::store::{resident_metrics, store_of, Keep, RunData};
use afsmc::mc::{run_study, StudyRun};
use afsmc::results::samples::samples_csv;
use afsmc::results::summary::summarize;
use afsmc::results::table::{sample_columns, to_csv};
use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::sim::metrics::METRIC_NAMES;
use afsmc::study::Study;
use std::path::{Path, PathBuf};

mod common;
use common::afsmc;

fn tmp(name: &str) -> PathBuf {
    common::tmp("store", name)
}

/// digital.toml (afsmc against smc-fixed, three specs, a `tv` headline) at 0.05 s with 10
/// samples × 3 noise replicates.
fn digital() -> Study {
    let src = include_str!("../studies/digital.toml")
        .replace("horizon = 2.0 ", "horizon = 0.05 ")
        .replace("samples = 200", "samples = 10")
        .replace("noise_replicates = 8", "noise_replicates = 3");
    Study::from_toml(&src).unwrap_or_else(|e| panic!("{e}"))
}

/// sensitivity.toml (a Saltelli design) at 0.05 s with 16 base rows.
fn saltelli() -> Study {
    let src =
        include_str!("../studies/sensitivity.toml").replace("horizon = 10.0", "horizon = 0.05");
    let mut s = Study::from_toml(&src).unwrap_or_else(|e| panic!("{e}"));
    s.sensitivity.as_mut().unwrap().base = 16;
    s
}

fn run(study: &Study) -> StudyRun {
    let n = match &study.sensitivity {
        Some(sp) => sp.design_size(&study.dists),
        None => study.samples,
    };
    let be = CpuBackend::new(Precision::F32);
    run_study(study, n, &be, &|_, _| {}).unwrap()
}

fn spill(study: &Study, dir: &Path) -> Keep {
    Keep::Spill {
        dir: dir.join("spill"),
        resident: resident_metrics(study),
    }
}

/// The summary, samples.csv and the typed columns as text, from `data`.
fn outputs(study: &Study, data: &dyn RunData) -> (String, String, String) {
    let summary = serde_json::to_string_pretty(&summarize(study, data)).unwrap();
    let csv = samples_csv(study, data);
    let cols = to_csv(&sample_columns(study, data, 0).unwrap());
    (summary, csv, cols)
}

fn assert_same(study: &Study, run: &StudyRun, tag: &str) {
    let dir = tmp(tag);
    let from_records = outputs(study, run);
    // Something diverges or not, a metric is finite or NaN: the check compares something.
    assert!(from_records.1.lines().count() > 1);
    for (what, keep) in [("all", Keep::All), ("spill", spill(study, &dir))] {
        let store = store_of(study, run, 0, &keep).unwrap();
        assert_eq!(store.spilled(), what == "spill");
        assert_eq!((store.samples(), store.runs()), (run.samples(), run.runs()));
        let from_store = outputs(study, &store);
        assert!(
            from_store.0 == from_records.0,
            "{tag}/{what}: the summaries differ"
        );
        assert!(
            from_store.1 == from_records.1,
            "{tag}/{what}: samples.csv differs"
        );
        assert!(
            from_store.2 == from_records.2,
            "{tag}/{what}: the typed columns differ"
        );
        // Every metric of every run, value by value and column by column.
        for ci in 0..study.controllers.len() {
            for m in METRIC_NAMES {
                let col = store.column(ci, m).unwrap();
                assert_eq!(col.len(), run.runs());
                for (k, got) in col.iter().enumerate() {
                    let want = RunData::value(run, ci, k, m);
                    assert_eq!(
                        store.value(ci, k, m).map(f64::to_bits),
                        want.map(f64::to_bits)
                    );
                    assert_eq!(got.to_bits(), want.unwrap_or(f64::NAN).to_bits(), "{m} {k}");
                }
            }
        }
        for k in 0..run.runs() {
            assert_eq!(store.plant(study, k), run.plants[k], "plant of run {k}");
        }
        assert_eq!(dir.join("spill").exists(), what == "spill");
        // The spill folder goes with the store.
        drop(store);
        assert!(!dir.join("spill").exists());
    }
}

#[test]
fn a_stored_run_has_the_records_statistics_with_replicates_and_two_controllers() {
    let study = digital();
    assert_eq!((study.controllers.len(), study.replicates), (2, 3));
    assert!(study.specs.len() >= 3);
    let run = run(&study);
    // The spilled store keeps only a few metrics in memory: the others come from disk.
    let resident = resident_metrics(&study);
    assert!(resident.len() < METRIC_NAMES.len() / 2, "{resident:?}");
    assert_same(&study, &run, "digital");
}

#[test]
fn a_stored_run_has_the_records_sobol_indices() {
    let study = saltelli();
    let run = run(&study);
    assert!(summarize(&study, &run).statistics.saltelli());
    assert_same(&study, &run, "saltelli");
}

#[test]
fn a_stored_run_from_a_later_first_sample_keys_its_noise_by_it() {
    let study = digital();
    let be = CpuBackend::new(Precision::F32);
    let run = afsmc::mc::run_range(&study, study.samples, 4..7, &be, &|_, _| {}).unwrap();
    let store = store_of(&study, &run, 4, &spill(&study, &tmp("range"))).unwrap();
    for k in 0..run.runs() {
        assert_eq!(store.plant(&study, k), run.plants[k], "plant of run {k}");
    }
}

/// paper-mc with a second controller at 0.02 s and 40 samples.
fn paper_mc(dir: &Path) -> PathBuf {
    let src = include_str!("../studies/paper-mc.toml")
        .replace("horizon = 10.0", "horizon = 0.02")
        .replace("samples = 1000", "samples = 40")
        .replace(
            "[monte_carlo]",
            "[[compare]]\nname = \"afsmc\"\n[[compare]]\nname = \"smc-fixed K=5\"\nkind = \"smc-fixed\"\nK = [5.0, 5.0]\n\n[monte_carlo]",
        );
    let p = dir.join("paper-mc.toml");
    std::fs::write(&p, src).unwrap();
    p
}

fn cli(args: &[String], spill_above: Option<&str>) {
    let mut c = afsmc();
    c.args(args).arg("--quiet");
    match spill_above {
        Some(v) => c.env("AFSMC_SPILL_ABOVE", v),
        None => c.env_remove("AFSMC_SPILL_ABOVE"),
    };
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Drop every `seconds` field of `v` (how long something took).
fn drop_seconds(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(o) => {
            o.remove("seconds");
            o.values_mut().for_each(drop_seconds);
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(drop_seconds),
        _ => {}
    }
}

/// summary.json's statistics (without where, when and how long it ran) and samples.csv of
/// `dir`.
fn files(dir: &Path) -> (serde_json::Value, String) {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    drop_seconds(&mut v);
    v["summary"].as_object_mut().unwrap().remove("backend");
    v.as_object_mut().unwrap().remove("provenance");
    (v, std::fs::read_to_string(dir.join("samples.csv")).unwrap())
}

#[test]
fn a_run_and_a_merge_that_spill_write_what_those_that_do_not_write() {
    let dir = tmp("cli");
    let study = paper_mc(&dir);
    let s = study.to_str().unwrap();
    let out = |t: &str| dir.join(t);
    let o = |t: &str| out(t).to_str().unwrap().to_owned();
    let run = |t: &str, extra: &[&str], spill: Option<&str>| {
        let mut a = vec!["run".to_owned(), s.to_owned(), "--out".to_owned(), o(t)];
        a.extend(
            [
                "--backend",
                "cpu",
                "--precision",
                "f32",
                "--step-check",
                "0",
            ]
            .iter()
            .chain(extra)
            .map(|x| x.to_string()),
        );
        cli(&a, spill)
    };
    // A run in several chunks joins them in a store.
    run("kept", &["--checkpoint-every", "16"], None);
    run("spilled", &["--checkpoint-every", "16"], Some("0"));
    // Two shards merged.
    run("shard0", &["--shard", "0/2"], None);
    run("shard1", &["--shard", "1/2"], None);
    // What a merge killed by a signal leaves: the next merge into that output replaces it.
    let stale = dir.join(".merged-kept.spill");
    std::fs::create_dir_all(&stale).unwrap();
    std::fs::write(stale.join("c0-m0.f64"), b"left by a killed merge").unwrap();
    for (t, spill) in [("merged-kept", None), ("merged-spilled", Some("0"))] {
        let a = [
            "merge".to_owned(),
            o("shard0"),
            o("shard1"),
            "--out".to_owned(),
            o(t),
        ];
        cli(&a, spill);
    }
    let want = files(&out("kept"));
    assert!(want.1.lines().count() == 1 + 2 * 40);
    let spilled = files(&out("spilled"));
    assert!(
        spilled.0 == want.0,
        "a run that spills: summary.json differs"
    );
    assert!(
        spilled.1 == want.1,
        "a run that spills: samples.csv differs"
    );
    let (mut merged, merged_spilled) = (files(&out("merged-kept")), files(&out("merged-spilled")));
    assert!(
        merged_spilled.0 == merged.0,
        "a merge that spills: summary.json differs"
    );
    assert!(
        merged_spilled.1 == merged.1,
        "a merge that spills: samples.csv differs"
    );
    // A merge runs its own step-size self-check; the rest is the unsharded run's.
    assert!(merged.0["summary"]["step_check"].is_object());
    merged.0["summary"]["step_check"] = serde_json::Value::Null;
    assert!(
        merged.0 == want.0,
        "the merge's summary.json differs from the run's"
    );
    assert!(
        merged.1 == want.1,
        "the merge's samples.csv differs from the run's"
    );
    // Nothing of the spill is left: only the run folders and the study file.
    let mut left: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        // An output folder's lock file stays beside it.
        .filter(|n| !(n.starts_with('.') && n.ends_with(".lock")))
        .collect();
    left.sort();
    assert_eq!(
        left,
        [
            "kept",
            "merged-kept",
            "merged-spilled",
            "paper-mc.toml",
            "shard0",
            "shard1",
            "spilled"
        ]
    );
    for t in ["spilled", "merged-spilled"] {
        for e in std::fs::read_dir(out(t)).unwrap() {
            let n = e.unwrap().file_name().to_string_lossy().into_owned();
            assert!(!n.contains("spill") && !n.contains("partial"), "{t}/{n}");
        }
    }
}
