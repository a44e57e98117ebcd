//! `samples.parquet`: samples.csv's table ([`super::table`]'s typed columns) as an Apache
//! Parquet file that pandas, polars and pyarrow read as it is.
//!
//! - Types: `controller` and `matrix` strings, `sample`, `replicate` and `base` 64-bit
//!   integers, `diverged` boolean, everything else f64. The metrics stay f64 although the
//!   default backends step in f32: the host finalizes every metric in f64 from the state's
//!   sums (a mean, a root of a mean), so an f32 column would round what afsmc computed.
//! - Missing values are null: a diverged plant's metrics, `diverged_at` of a plant that did
//!   not diverge, a load time that never comes (samples.csv's 1e30).
//! - Each field's metadata holds its `unit` and `meaning` (samples.columns.json's); the
//!   schema's metadata and the file's key-value list both hold the resolved study (`afsmc.study_toml`), the seed
//!   (`afsmc.seed`), the version (`afsmc.version`) and the provenance (`afsmc.provenance`,
//!   JSON).
//! - Snappy-compressed, written in row groups of [`ROW_GROUP`] rows, one group's columns
//!   in memory at a time.

use super::columns::samples_columns;
use super::provenance::Provenance;
use super::table::{sample_columns_of, sample_rows, Values};
use crate::mc::RunData;
use crate::study::Study;
use arrow_array::{ArrayRef, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use std::collections::HashMap;
use std::io::Write;
use std::sync::Arc;

/// Rows per row group (and per batch built in memory).
pub const ROW_GROUP: usize = 1 << 16;

fn arrow_type(v: &Values) -> DataType {
    match v {
        Values::Text(_) => DataType::Utf8,
        Values::Int(_) => DataType::Int64,
        Values::Bool(_) => DataType::Boolean,
        Values::Float(_) => DataType::Float64,
    }
}

fn array(v: Values) -> ArrayRef {
    match v {
        Values::Text(v) => Arc::new(StringArray::from(v)),
        Values::Int(v) => Arc::new(Int64Array::from(v)),
        Values::Bool(v) => Arc::new(BooleanArray::from(v)),
        Values::Float(v) => Arc::new(Float64Array::from_iter(
            v.into_iter().map(|x| (!x.is_nan()).then_some(x)),
        )),
    }
}

fn other(e: impl std::fmt::Display) -> std::io::Error {
    std::io::Error::other(format!("samples.parquet: {e}"))
}

/// Write the run's table as Parquet to `w` (see the module docs).
pub fn write_samples_parquet(
    study: &Study,
    run: &dyn RunData,
    provenance: &Provenance,
    w: &mut (dyn Write + Send),
) -> std::io::Result<()> {
    let pairs = sample_rows(study, run);
    // The schema from the first rows' columns (their types do not depend on the rows).
    let probe = sample_columns_of(study, run, 0, &pairs[..pairs.len().min(1)])?;
    let described: HashMap<String, (String, String)> = samples_columns(study)
        .into_iter()
        .map(|c| (c.name, (c.unit, c.meaning)))
        .collect();
    let fields: Vec<Field> = probe
        .iter()
        .map(|c| {
            let (unit, meaning) = described.get(&c.name).cloned().unwrap_or_default();
            Field::new(
                &c.name,
                arrow_type(&c.values),
                matches!(c.values, Values::Float(_)),
            )
            .with_metadata(HashMap::from([
                ("unit".to_string(), unit),
                ("meaning".to_string(), meaning),
            ]))
        })
        .collect();
    let meta = [
        ("afsmc.study_toml", study.resolved_toml()),
        ("afsmc.seed", study.seed.to_string()),
        ("afsmc.version", env!("CARGO_PKG_VERSION").to_string()),
        (
            "afsmc.provenance",
            serde_json::to_string(provenance).map_err(other)?,
        ),
    ];
    // Twice: in the Arrow schema (what pyarrow, pandas and polars show as the schema's
    // metadata) and in the file's own key-value list (what a Parquet reader without Arrow
    // sees; the writer puts only the encoded schema there).
    let schema = Arc::new(Schema::new_with_metadata(
        fields,
        meta.iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect::<HashMap<String, String>>(),
    ));
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .set_max_row_group_row_count(Some(ROW_GROUP))
        .set_key_value_metadata(Some(
            meta.into_iter()
                .map(|(k, v)| KeyValue::new(k.to_string(), v))
                .collect(),
        ))
        .build();
    let mut writer = ArrowWriter::try_new(w, schema.clone(), Some(props)).map_err(other)?;
    for part in pairs.chunks(ROW_GROUP) {
        let arrays: Vec<ArrayRef> = sample_columns_of(study, run, 0, part)?
            .into_iter()
            .map(|c| array(c.values))
            .collect();
        let batch = RecordBatch::try_new(schema.clone(), arrays).map_err(other)?;
        writer.write(&batch).map_err(other)?;
    }
    writer.close().map_err(other)?;
    Ok(())
}
