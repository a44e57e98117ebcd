//! `[reference]`: the cosine family's parameters, then the path the reference follows
//! (which needs the model's link lengths).

use super::super::raw::RawPath;
use super::super::StudyError;
use super::shared::span_line;
use crate::model::kinematics::{CosinePath, Geometry, Trajectory};
use crate::model::ArmParams;
use crate::study::scenario;
use toml::Spanned;

/// The `[reference]` table as typed (empty when absent), the line of its header, and the
/// cosine path it sets (the paper's values where unset), each value finite.
pub(super) fn cosine_path(
    reference: Option<Spanned<RawPath>>,
    src: &str,
) -> Result<(Option<usize>, RawPath, CosinePath), StudyError> {
    let (ref_line, rp) = match reference {
        Some(r) => (span_line(src, r.span()), r.into_inner()),
        None => (None, RawPath::default()),
    };
    let p0 = CosinePath::paper();
    let path = CosinePath {
        cx: rp.cx.unwrap_or(p0.cx),
        ax: rp.ax.unwrap_or(p0.ax),
        wx: rp.wx.unwrap_or(p0.wx),
        phx: rp.phx.unwrap_or(p0.phx),
        cy: rp.cy.unwrap_or(p0.cy),
        ay: rp.ay.unwrap_or(p0.ay),
        wy: rp.wy.unwrap_or(p0.wy),
        phy: rp.phy.unwrap_or(p0.phy),
    };
    for (n, v) in [
        ("cx", path.cx),
        ("ax", path.ax),
        ("wx", path.wx),
        ("phx", path.phx),
        ("cy", path.cy),
        ("ay", path.ay),
        ("wy", path.wy),
        ("phy", path.phy),
    ] {
        if !v.is_finite() {
            return Err(StudyError::new(
                format!("reference.{n}"),
                format!("must be finite (got {v})"),
            ));
        }
    }

    Ok((ref_line, rp, path))
}

/// The path the reference follows: `[reference] kind` and its keys, on the model's arm.
pub(super) fn trajectory(
    rp: &RawPath,
    path: CosinePath,
    model: &ArmParams,
    dir: Option<&std::path::Path>,
    ref_line: Option<usize>,
) -> Result<Trajectory, StudyError> {
    let geometry = Geometry {
        l1: model.l1,
        l2: model.l2,
    };
    scenario::trajectory(
        &scenario::PathKeys {
            kind: rp.kind.as_deref(),
            cosine_set: [
                ("cx", rp.cx.is_some()),
                ("ax", rp.ax.is_some()),
                ("wx", rp.wx.is_some()),
                ("phx", rp.phx.is_some()),
                ("cy", rp.cy.is_some()),
                ("ay", rp.ay.is_some()),
                ("wy", rp.wy.is_some()),
                ("phy", rp.phy.is_some()),
            ],
            points: rp.points.as_deref(),
            move_time: rp.move_time.as_ref(),
            dwell: rp.dwell.as_ref(),
            file: rp.file.as_deref(),
        },
        path,
        &geometry,
        dir,
    )
    .map_err(|(f, m)| StudyError::new(f, m).at(ref_line))
}
