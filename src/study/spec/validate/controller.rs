//! `[controller]` and `[[compare]]`: the law and its gains, and the variants run on the
//! same plants (each unset key inherits `[controller]`'s).

use super::super::raw::RawController;
use super::super::{NamedController, StudyError};
use super::shared::{span_line, split_field};
use crate::control::{ControllerKind, GainSpec, NSETS};
use crate::model::digital::{SwitchProblem, VelocityEstimate};
use toml::Spanned;

/// The controllers' velocity-estimator settings against the plants' estimate: each must be
/// one that `velocity` reads, and the plants then run with it (checked per plant at run).
pub(super) fn check_sensor(
    controllers: &[NamedController],
    velocity: crate::model::digital::VelocityEstimate,
) -> Result<(), StudyError> {
    for (i, c) in controllers.iter().enumerate() {
        let at = |k: &str| {
            if controllers.len() > 1 {
                format!("compare[{i}].{k}")
            } else {
                format!("controller.{k}")
            }
        };
        // The controller's own estimate, or the plants'.
        let own = c
            .sensor
            .iter()
            .find(|s| s.0 == "velocity")
            .map(|s| VelocityEstimate::of_code(s.1));
        let kind = own.unwrap_or(velocity);
        let reads = crate::model::digital::DigitalSpec {
            velocity: kind,
            ..Default::default()
        };
        if let Some(k) = own {
            let has = |n: &str| c.sensor.iter().any(|s| s.0 == n);
            match k.switch_problem(velocity, &has) {
                Some(SwitchProblem::Exact) => {
                    return Err(StudyError::new(
                        at("velocity"),
                        "\"exact\" reads noise_qd, which plants with a position-based estimate cannot carry",
                    ))
                }
                Some(SwitchProblem::Needs(r)) => {
                    return Err(StudyError::new(
                        at(r),
                        format!(
                            "velocity = \"{}\" needs it (the plants' velocity = \"{}\" has none)",
                            k.name(),
                            velocity.name()
                        ),
                    ))
                }
                None => {}
            }
        }
        for &(k, v) in &c.sensor {
            if k == "velocity" {
                continue;
            }
            let at = at(k);
            if !reads.uses(k) {
                return Err(StudyError::new(
                    at,
                    format!(
                        "velocity = \"{}\" does not read it (a setting of plant.{})",
                        kind.name(),
                        crate::model::digital::users_of(k)
                    ),
                ));
            }
            if k == "vel_alpha" && v >= 1.0 {
                return Err(StudyError::new(at, format!("must be below 1 (got {v})")));
            }
        }
    }
    Ok(())
}

/// The study's controllers: `[controller]` alone, or each `[[compare]]` entry.
pub(super) fn controllers(
    controller: Spanned<RawController>,
    compare: Option<Vec<Spanned<RawController>>>,
    src: &str,
) -> Result<Vec<NamedController>, StudyError> {
    let base_line = span_line(src, controller.span());
    let base = controller.into_inner();
    let mut controllers = vec![];
    let base_named = build_controller(&base, None, "controller").map_err(|e| e.at(base_line))?;
    match compare {
        None => controllers.push(base_named),
        Some(list) => {
            if list.is_empty() {
                return Err(StudyError::new("compare", "empty list of controllers"));
            }
            for (i, v) in list.into_iter().enumerate() {
                let line = span_line(src, v.span());
                let c = build_controller(v.get_ref(), Some(&base), &format!("compare[{i}]"))
                    .map_err(|e| e.at(line))?;
                if controllers
                    .iter()
                    .any(|o: &NamedController| o.name == c.name)
                {
                    return Err(StudyError::new(
                        format!("compare[{i}].name"),
                        format!("duplicate controller name '{}'", c.name),
                    )
                    .at(line));
                }
                controllers.push(c);
            }
        }
    }
    Ok(controllers)
}

fn build_controller(
    c: &RawController,
    base: Option<&RawController>,
    prefix: &str,
) -> Result<NamedController, StudyError> {
    let pick = |get: &dyn Fn(&RawController) -> Option<f64>| get(c).or_else(|| base.and_then(get));
    let kind_s = c
        .kind
        .clone()
        .or_else(|| base.and_then(|b| b.kind.clone()))
        .ok_or_else(|| {
            StudyError::new(
                format!("{prefix}.kind"),
                "missing field (smc-fixed, smc-fuzzy or afsmc)",
            )
        })?;
    let kind: ControllerKind = kind_s
        .parse()
        .map_err(|m: String| StudyError::new(format!("{prefix}.kind"), m))?;
    let d = GainSpec::paper_defaults();
    let arr2 = |get: &dyn Fn(&RawController) -> Option<[f64; 2]>, def| {
        get(c).or_else(|| base.and_then(get)).unwrap_or(def)
    };
    let theta_v = c
        .theta0
        .clone()
        .or_else(|| base.and_then(|b| b.theta0.clone()));
    let theta0 = match theta_v {
        None => d.theta0,
        Some(v) => parse_theta0(&v).map_err(|m| StudyError::new(format!("{prefix}.theta0"), m))?,
    };
    let gains = GainSpec {
        lambda: arr2(&|r| r.lambda, d.lambda),
        a: arr2(&|r| r.A, d.a),
        k: arr2(&|r| r.K, d.k),
        centres: c
            .centres
            .or(base.and_then(|b| b.centres))
            .unwrap_or(d.centres),
        sigma: pick(&|r| r.sigma).unwrap_or(d.sigma),
        theta0,
        eta: pick(&|r| r.eta).unwrap_or(d.eta),
        gamma: pick(&|r| r.gamma).unwrap_or(d.gamma),
        eps: pick(&|r| r.eps).unwrap_or(d.eps),
        mu0: pick(&|r| r.mu0).unwrap_or(d.mu0),
        dead_zone: pick(&|r| r.dead_zone).unwrap_or(d.dead_zone),
        leakage: pick(&|r| r.leakage).unwrap_or(d.leakage),
        mu_max: pick(&|r| r.mu_max).unwrap_or(d.mu_max),
        theta_max: pick(&|r| r.theta_max).unwrap_or(d.theta_max),
    };
    gains
        .validate(prefix)
        .map_err(|m| split_field(StudyError::new("", m)))?;
    let name = c.name.clone().unwrap_or_else(|| match kind {
        ControllerKind::SmcFixed => format!("smc-fixed K={}", gains.k[0]),
        _ => kind.name().to_string(),
    });
    let settings: [(&'static str, Option<f64>); 5] = [
        ("vel_cutoff", pick(&|r| r.vel_cutoff)),
        ("vel_bandwidth", pick(&|r| r.vel_bandwidth)),
        ("vel_alpha", pick(&|r| r.vel_alpha)),
        ("vel_beta", pick(&|r| r.vel_beta)),
        ("vel_lipschitz", pick(&|r| r.vel_lipschitz)),
    ];
    let mut sensor = vec![];
    // The estimate itself first (`set` then reads the settings against it).
    if let Some(name) = c
        .velocity
        .clone()
        .or_else(|| base.and_then(|b| b.velocity.clone()))
    {
        let kind = VelocityEstimate::of_name(&name).ok_or_else(|| {
            StudyError::new(
                format!("{prefix}.velocity"),
                format!("unknown velocity '{name}'"),
            )
        })?;
        sensor.push(("velocity", kind.code()));
    }
    for (k, v) in settings {
        if let Some(v) = v {
            if !v.is_finite() || v <= 0.0 {
                return Err(StudyError::new(
                    format!("{prefix}.{k}"),
                    format!("must be a finite number > 0 (got {v})"),
                ));
            }
            sensor.push((k, v));
        }
    }
    Ok(NamedController {
        name,
        kind,
        gains,
        sensor,
    })
}

/// `theta0 = [5 numbers]` (both joints) or `[[5], [5]]` (per joint).
fn parse_theta0(v: &toml::Value) -> Result<[[f64; NSETS]; 2], String> {
    let num = |x: &toml::Value| match x {
        toml::Value::Float(f) => Ok(*f),
        toml::Value::Integer(i) => Ok(*i as f64),
        _ => Err("expected numbers".to_string()),
    };
    let row = |x: &toml::Value| -> Result<[f64; NSETS], String> {
        let a = x.as_array().ok_or("expected an array of 5 numbers")?;
        if a.len() != NSETS {
            return Err(format!("expected 5 consequents NM..PM (got {})", a.len()));
        }
        let mut r = [0.0; NSETS];
        for (i, e) in a.iter().enumerate() {
            r[i] = num(e)?;
        }
        Ok(r)
    };
    let a = v
        .as_array()
        .ok_or("expected [5 numbers] or [[5 numbers], [5 numbers]]")?;
    if a.len() == 2 && a.iter().all(|x| x.is_array()) {
        Ok([row(&a[0])?, row(&a[1])?])
    } else {
        let r = row(v)?;
        Ok([r, r])
    }
}
