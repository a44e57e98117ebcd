//! `samples.columns.json`: beside samples.csv, the name, unit and meaning of
//! every column, in the header's order, written by the same writer `run` and `merge` use.

use afsmc::sim::cpu::{CpuBackend, Precision};
use afsmc::study::{Study, PARAMS};

#[test]
fn every_csv_column_has_its_unit_and_meaning_in_samples_columns_json() {
    let study = Study::from_toml(
        "[sim]\nhorizon = 0.1\ndt = 1e-4\n[plant]\nm1 = { pct = 20 }\n[controller]\nkind = \"afsmc\"\n\
         [monte_carlo]\nsamples = 3\nseed = 5\n[report]\nworst = 1\n",
    )
    .unwrap();
    let be = CpuBackend::new(Precision::F64);
    let run = afsmc::mc::run_study(&study, study.samples, &be, &|_, _| {}).unwrap();
    let summary = afsmc::results::summary::summarize(&study, &run);
    let out = std::env::temp_dir().join(format!("afsmc-columns-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    afsmc::run::study_out::write_all(&study, &run, &summary, &out, &|_| {}).unwrap();

    let csv = std::fs::read_to_string(out.join("samples.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    // The header stays plain names (pandas reads it as is): no unit in it.
    assert!(header.iter().all(|h| !h.contains('[') && !h.contains('(')));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("samples.columns.json")).unwrap())
            .unwrap();
    assert_eq!(j["schema"], "afsmc.samples.columns/1");
    let cols = j["columns"].as_array().unwrap();
    let names: Vec<&str> = cols.iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert_eq!(names, header, "one entry per csv column, in order");
    for c in cols {
        assert!(
            !c["meaning"].as_str().unwrap().is_empty(),
            "column without meaning: {c}"
        );
        assert!(c["unit"].is_string(), "{c}");
    }
    let col = |n: &str| cols.iter().find(|c| c["name"] == n).unwrap();
    for p in PARAMS {
        assert_eq!(col(p.0)["unit"], p.2, "{}", p.0);
    }
    // Metrics: stored in SI, printed in the report's unit.
    let pos = col("task.pos.max");
    assert_eq!(pos["unit"], "m");
    assert_eq!(pos["report_unit"], "mm");
    assert_eq!(pos["report_scale"].as_f64(), Some(1e3));
    assert_eq!(col("joint1.pos.max")["unit"], "rad");
    assert_eq!(col("tau.max")["unit"], "N·m");
    assert_eq!(col("diverged_at")["unit"], "s");
    assert!(col("m1").get("report_unit").is_none());
    let _ = std::fs::remove_dir_all(&out);
}

/// The README's metric table is the generated one (the same functions as
/// samples.columns.json), and every metric's meaning says more than its name.
#[test]
fn the_readme_metric_table_is_generated_from_the_column_dictionary() {
    let table = afsmc::results::columns::metric_table_markdown();
    for m in afsmc::sim::metrics::METRIC_NAMES {
        let d = afsmc::results::units::metric_definition(m);
        assert!(d != *m && d.len() > m.len() + 10, "{m}: `{d}`");
        assert!(table.contains(&format!("| `{m}` |")), "{m}");
    }
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let (begin, end) = (
        "<!-- metric table: begin -->\n",
        "<!-- metric table: end -->",
    );
    let at = readme
        .find(begin)
        .expect("README has the metric table markers")
        + begin.len();
    let len = readme[at..].find(end).expect("end marker");
    assert!(
        readme[at..at + len] == table,
        "README's metric table differs from the generated one; put this between the markers:\n{table}"
    );
}
