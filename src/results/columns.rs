//! `samples.columns.json`: samples.csv's column dictionary, each column's SI unit and
//! meaning (and a metric's report unit and scale). Units stay out of the csv's header, so
//! pandas reads the csv as is.

use super::samples::samples_csv_header;
use super::units::{metric_definition, metric_si_unit, metric_unit};
use crate::study::{Study, PARAMS};
use serde::Serialize;

/// The schema tag of `samples.columns.json`.
pub const SAMPLES_COLUMNS_SCHEMA: &str = "afsmc.samples.columns/1";

/// One column of `samples.csv` as `samples.columns.json` describes it.
#[derive(Debug, Clone, Serialize)]
pub struct CsvColumn {
    pub name: String,
    /// The SI unit of the csv's values ("" for a dimensionless or non-numeric column).
    pub unit: String,
    pub meaning: String,
    /// Metrics only: the unit the report prints them in, and the factor from `unit` to it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub report_unit: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub report_scale: Option<f64>,
}

/// Every column of `samples.csv`, in the header's order (the names are taken from
/// [`samples_csv_header`], so the two cannot drift apart).
pub fn samples_columns(study: &Study) -> Vec<CsvColumn> {
    let metrics = crate::sim::metrics::METRIC_NAMES;
    samples_csv_header(study)
        .trim_end()
        .split(',')
        .map(|name| {
            let col = |unit: &str, meaning: String| CsvColumn {
                name: name.to_string(),
                unit: unit.to_string(),
                meaning,
                report_unit: None,
                report_scale: None,
            };
            if let Some(p) = PARAMS.iter().find(|p| p.0 == name) {
                col(p.2, format!("sampled plant parameter: {}", p.1))
            } else if metrics.contains(&name) {
                let (scale, unit) = metric_unit(name);
                CsvColumn {
                    report_unit: Some(unit.to_string()),
                    report_scale: Some(scale),
                    ..col(
                        metric_si_unit(name),
                        format!(
                            "metric: {} (empty when the plant diverged)",
                            metric_definition(name)
                        ),
                    )
                }
            } else {
                let meaning = match name {
                    "controller" => {
                        "controller name ([controller] or [[compare]] name; ',' written as ';')"
                    }
                    "sample" => "sample id, 0-based, in the whole study",
                    "replicate" => {
                        "noise replicate of the sample, 0-based ([monte_carlo] noise_replicates: same parameters, independent measurement noise; always 0 without replicates)"
                    }
                    "diverged" => {
                        "1 when the plant diverged (its metric cells are then empty), else 0"
                    }
                    "diverged_at" => "time at which the plant diverged (empty when it did not)",
                    "matrix" => "Saltelli design matrix of the row (A, B or AB_i)",
                    "base" => "base row of the Saltelli design",
                    _ => "",
                };
                col(if name == "diverged_at" { "s" } else { "" }, meaning.into())
            }
        })
        .collect()
}

/// The README's metric table (Markdown): every metric a spec, headline or tune objective
/// can name, with its stored (SI) unit, the report's unit and its meaning, from the same
/// functions as samples.columns.json (a test keeps the README's copy equal to it).
pub fn metric_table_markdown() -> String {
    let mut s =
        String::from("| metric | unit (csv, json) | report unit | meaning |\n|---|---|---|---|\n");
    for m in crate::sim::metrics::METRIC_NAMES {
        let si = metric_si_unit(m);
        let (_, shown) = metric_unit(m);
        let cell = |u: &str| {
            if u.is_empty() {
                "–".to_string()
            } else {
                u.to_string()
            }
        };
        s += &format!(
            "| `{m}` | {} | {} | {} |\n",
            cell(si),
            cell(shown),
            metric_definition(m).replace('|', "\\|")
        );
    }
    s
}

/// The text of `samples.columns.json`.
pub fn samples_columns_json(study: &Study) -> anyhow::Result<String> {
    #[derive(Serialize)]
    struct Doc {
        schema: &'static str,
        file: &'static str,
        columns: Vec<CsvColumn>,
    }
    let doc = Doc {
        schema: SAMPLES_COLUMNS_SCHEMA,
        file: "samples.csv",
        columns: samples_columns(study),
    };
    Ok(serde_json::to_string_pretty(&doc)? + "\n")
}
