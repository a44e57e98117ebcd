//! `[model]`: what the controller believes (Table 2 where unset).

use super::super::raw::RawModel;
use super::super::StudyError;
use super::shared::{parse_gravity, span_line, split_field};
use crate::model::{ArmParams, Gravity};
use toml::Spanned;

/// The checked `[model]` arm (its errors at the table's header line).
pub(super) fn model_arm(
    model: Option<Spanned<RawModel>>,
    src: &str,
) -> Result<ArmParams, StudyError> {
    let (model_line, rm) = match model {
        Some(m) => (span_line(src, m.span()), m.into_inner()),
        None => (None, RawModel::default()),
    };
    let a0 = ArmParams::paper();
    let model = ArmParams {
        m1: rm.m1.unwrap_or(a0.m1),
        m2: rm.m2.unwrap_or(a0.m2),
        l1: rm.l1.unwrap_or(a0.l1),
        l2: rm.l2.unwrap_or(a0.l2),
        s1: rm.s1.unwrap_or(a0.s1),
        s2: rm.s2.unwrap_or(a0.s2),
        i1: rm.I1.unwrap_or(a0.i1),
        i2: rm.I2.unwrap_or(a0.i2),
        g: rm.g.unwrap_or(a0.g),
        payload: 0.0,
        gravity: match &rm.gravity {
            Some(s) => parse_gravity("model.gravity", s).map_err(|e| e.at(model_line))?,
            None => Gravity::Physical,
        },
    };
    model
        .validate("model")
        .map_err(|m| StudyError {
            line: model_line,
            field: String::new(),
            message: m,
        })
        .map_err(split_field)?;
    Ok(model)
}
