//! `[plant]`: the real robots. Each perturbable parameter of [`PARAMS`] a number or a
//! distribution in its physical range (unset = the model's value, or the paper's
//! disturbance and no friction), then the keys that are not distributions, then the
//! digital parameters that depend on each other.

use super::super::{StudyError, PARAMS};
use super::shared::{finite_pos, parse_gravity, span_line};
use crate::model::digital::{VelocityEstimate, MAX_DELAY};
use crate::model::{ArmParams, Gravity, PlantSpec, ToneSpec, NEVER};
use crate::sim::Mode;
use crate::study::dist::Dist;
use crate::study::scenario;
use std::collections::BTreeMap;
use toml::Spanned;

/// The `[plant]` table as typed: key → value with its span.
type RawPlant = BTreeMap<String, Spanned<toml::Value>>;

/// The digital parameters that need a digital controller (`sim.mode = "sampled"`).
const SAMPLED_ONLY: &[&str] = &[
    "rate_max1",
    "rate_max2",
    "counts1",
    "counts2",
    "noise_q1",
    "noise_q2",
    "noise_qd1",
    "noise_qd2",
    "vel_cutoff",
    "vel_bandwidth",
    "vel_alpha",
    "vel_beta",
    "vel_lipschitz",
    "delay",
];

/// Plant keys that are not distributions.
const PLANT_SCALARS: &[&str] = &["coulomb_vs", "gravity", "velocity", "tones"];

/// The checked `[plant]` table.
pub(super) struct Plant {
    /// One distribution per entry of [`PARAMS`].
    pub(super) dists: Vec<Dist>,
    pub(super) coulomb_vs: f64,
    pub(super) plant_gravity: Gravity,
    pub(super) velocity: VelocityEstimate,
    pub(super) tones: Option<ToneSpec>,
}

/// The `[plant]` checks in order: the distributions, the scalar keys, unknown keys, the
/// digital parameters together.
pub(super) fn plant(
    raw: Option<RawPlant>,
    src: &str,
    model: &ArmParams,
    mode: Mode,
    horizon: f64,
) -> Result<Plant, StudyError> {
    let paper = PlantSpec::paper();
    let mut plant = raw.unwrap_or_default();
    let (dists, lines) = plant_dists(&mut plant, src, model, &paper, mode)?;
    check_loads(&dists, &lines, horizon)?;
    let mut p = Plant {
        dists,
        coulomb_vs: paper.coulomb_vs,
        plant_gravity: model.gravity,
        velocity: VelocityEstimate::Exact,
        tones: None,
    };
    plant_scalars(&mut plant, src, mode, &mut p)?;
    unknown_plant_key(plant, src)?;
    check_digital(&p.dists, p.velocity)?;
    Ok(p)
}

/// The distribution of every entry of [`PARAMS`], taken out of `plant` (the model's or
/// the paper's nominal value where unset), and the line of each key that was set.
fn plant_dists(
    plant: &mut RawPlant,
    src: &str,
    model: &ArmParams,
    paper: &PlantSpec,
    mode: Mode,
) -> Result<(Vec<Dist>, Vec<Option<usize>>), StudyError> {
    let nominal = |name: &str| -> f64 {
        match name {
            "m1" => model.m1,
            "m2" => model.m2,
            "s1" => model.s1,
            "s2" => model.s2,
            "I1" => model.i1,
            "I2" => model.i2,
            "l1" => model.l1,
            "l2" => model.l2,
            "dist_amp1" => paper.dist_amp[0],
            "dist_amp2" => paper.dist_amp[1],
            "dist_freq1" => paper.dist_freq[0],
            "dist_freq2" => paper.dist_freq[1],
            "step_time" | "pick_time" | "drop_time" => NEVER,
            _ => 0.0,
        }
    };
    let mut dists = Vec::with_capacity(PARAMS.len());
    let mut lines = Vec::with_capacity(PARAMS.len());
    for (name, _, _) in PARAMS {
        let field = format!("plant.{name}");
        let nom = nominal(name);
        let d = match plant.remove(*name) {
            None => {
                lines.push(None);
                Dist::Fixed(nom)
            }
            Some(v) => {
                let line = span_line(src, v.span());
                lines.push(line);
                let d = Dist::from_toml(v.get_ref(), Some(nom), &field)
                    .map_err(|e| StudyError::new(e.field, e.message).at(line))?;
                plant_range(name, &d, &field).map_err(|e| e.at(line))?;
                if SAMPLED_ONLY.contains(name)
                    && mode == Mode::Continuous
                    && !(d.is_fixed() && d.inverse_cdf(0.5) == 0.0)
                {
                    return Err(StudyError::new(
                        field,
                        "a digital-controller effect: only meaningful with sim.mode = \"sampled\"",
                    )
                    .at(line));
                }
                d
            }
        };
        dists.push(d);
    }
    Ok((dists, lines))
}

/// The load settings that would silently do nothing: a payload never picked up, a step load
/// never switched on, a drop not after its pick, a switch time at or after the horizon. Each
/// error is at the line of the key it names (when set).
///
/// A time given as a distribution is compared by its support (its bounds, infinite where
/// unbounded), so that the check holds for every plant sampled: `drop_time`'s lowest value
/// must lie after `pick_time`'s highest (the two are drawn independently), and a switch
/// time's highest value before the horizon.
fn check_loads(dists: &[Dist], lines: &[Option<usize>], horizon: f64) -> Result<(), StudyError> {
    let at = |name: &str| PARAMS.iter().position(|p| p.0 == name).expect("known");
    let d = |name: &str| &dists[at(name)];
    let line = |name: &str| lines[at(name)];
    // A load is on where it can be non-zero (as `Study::param_on`); a time is set unless it
    // is the default `NEVER`.
    let on = |name: &str| !(d(name).is_fixed() && d(name).inverse_cdf(0.5) == 0.0);
    let set = |name: &str| !(d(name).is_fixed() && d(name).inverse_cdf(0.5) == NEVER);
    let show = |name: &str| {
        let x = d(name);
        if x.is_fixed() {
            format!("{} s", x.inverse_cdf(0.5))
        } else {
            format!("{x}")
        }
    };
    if on("payload_carried") && !set("pick_time") {
        return Err(StudyError::new(
            "plant.pick_time",
            format!(
                "missing: plant.payload_carried = {} is carried from pick_time to drop_time, and without pick_time it is never picked up",
                d("payload_carried")
            ),
        )
        .at(line("payload_carried")));
    }
    for name in ["step_load1", "step_load2"] {
        if on(name) && !set("step_time") {
            return Err(StudyError::new(
                "plant.step_time",
                format!(
                    "missing: plant.{name} = {} switches on at step_time, and without step_time it never acts",
                    d(name)
                ),
            )
            .at(line(name)));
        }
    }
    // A drop at the pick carries the payload for no step at all: drop_time must be later.
    if set("pick_time") && set("drop_time") {
        let pick_hi = d("pick_time").support().1;
        let drop_lo = d("drop_time").support().0;
        if drop_lo <= pick_hi {
            return Err(StudyError::new(
                "plant.drop_time",
                format!(
                    "must be after plant.pick_time for every plant (drop_time = {}, pick_time = {}): the payload would not be carried",
                    show("drop_time"),
                    show("pick_time")
                ),
            )
            .at(line("drop_time")));
        }
    }
    for (name, what) in [
        ("step_time", "the step load never acts"),
        ("pick_time", "the payload is never picked up"),
    ] {
        if set(name) && d(name).support().1 >= horizon {
            let (is, whom) = if d(name).is_fixed() {
                ("is at or after", "")
            } else {
                ("reaches", "on some plants ")
            };
            return Err(StudyError::new(
                format!("plant.{name}"),
                format!(
                    "= {} {is} the horizon (sim.horizon = {horizon} s): {whom}{what}",
                    show(name)
                ),
            )
            .at(line(name)));
        }
    }
    Ok(())
}

/// The keys of `plant` that are not distributions ([`PLANT_SCALARS`]), taken out of it
/// into `p`.
fn plant_scalars(
    plant: &mut RawPlant,
    src: &str,
    mode: Mode,
    p: &mut Plant,
) -> Result<(), StudyError> {
    for key in PLANT_SCALARS {
        if let Some(v) = plant.remove(*key) {
            let line = span_line(src, v.span());
            let field = format!("plant.{key}");
            match (*key, v.get_ref()) {
                ("coulomb_vs", toml::Value::Float(x)) => {
                    p.coulomb_vs = finite_pos(&field, *x).map_err(|e| e.at(line))?
                }
                ("coulomb_vs", toml::Value::Integer(x)) => {
                    p.coulomb_vs = finite_pos(&field, *x as f64).map_err(|e| e.at(line))?
                }
                ("gravity", toml::Value::String(s)) => {
                    p.plant_gravity = parse_gravity(&field, s).map_err(|e| e.at(line))?
                }
                ("velocity", toml::Value::String(s)) => {
                    p.velocity = parse_velocity(&field, s, mode).map_err(|e| e.at(line))?
                }
                ("tones", v) => {
                    p.tones = Some(
                        scenario::tone_spec(v, &field)
                            .map_err(|(f, m)| StudyError::new(f, m).at(line))?,
                    )
                }
                _ => {
                    return Err(StudyError::new(
                        field,
                        "wrong type (a number for coulomb_vs, a string for gravity and velocity, a table for tones)",
                    )
                    .at(line))
                }
            }
        }
    }
    Ok(())
}

/// The first key left in `plant` (none should be) is an error.
fn unknown_plant_key(plant: RawPlant, src: &str) -> Result<(), StudyError> {
    if let Some((k, v)) = plant.into_iter().next() {
        let names: Vec<&str> = PARAMS
            .iter()
            .map(|p| p.0)
            .chain(PLANT_SCALARS.iter().copied())
            .collect();
        return Err(StudyError::new(
            format!("plant.{k}"),
            format!("unknown key (expected one of {})", names.join(", ")),
        )
        .at(span_line(src, v.span())));
    }
    Ok(())
}

fn parse_velocity(field: &str, s: &str, mode: Mode) -> Result<VelocityEstimate, StudyError> {
    let Some(v) = VelocityEstimate::of_name(s) else {
        return Err(StudyError::new(
            field,
            format!(
                "unknown velocity '{s}' (expected one of {})",
                VelocityEstimate::names()
            ),
        ));
    };
    if v != VelocityEstimate::Exact && mode == Mode::Continuous {
        return Err(StudyError::new(
            field,
            format!(
                "velocity = \"{s}\" is an estimate of a digital controller: only meaningful with sim.mode = \"sampled\""
            ),
        ));
    }
    Ok(v)
}

/// The digital parameters that depend on each other.
fn check_digital(dists: &[Dist], velocity: VelocityEstimate) -> Result<(), StudyError> {
    let d = |name: &str| &dists[PARAMS.iter().position(|p| p.0 == name).expect("known")];
    let zero = |x: &Dist| x.is_fixed() && x.inverse_cdf(0.5) == 0.0;
    let on = |name: &str| !zero(d(name));
    // Whether the selected estimate reads each setting: one definition, the plant's.
    let probe = crate::model::digital::DigitalSpec {
        velocity,
        ..Default::default()
    };
    for (name, _) in probe.estimator_settings() {
        if on(name) && !probe.uses(name) {
            let what = match name {
                "vel_cutoff" => "filters the differenced velocity: needs plant.velocity = \"difference\"",
                "vel_bandwidth" => "the bandwidth of a tracker: needs plant.velocity = \"alpha-beta\" or \"observer\"",
                "vel_alpha" | "vel_beta" => "a gain of the alpha-beta tracker: needs plant.velocity = \"alpha-beta\"",
                _ => "the Levant differentiator's constant: needs plant.velocity = \"levant\"",
            };
            return Err(StudyError::new(format!("plant.{name}"), what));
        }
    }
    match velocity {
        VelocityEstimate::AlphaBeta if on("vel_bandwidth") == on("vel_alpha") => {
            return Err(StudyError::new(
                "plant.vel_bandwidth",
                "the alpha-beta tracker is set by one of vel_bandwidth (Hz) or vel_alpha (with an optional vel_beta)",
            ))
        }
        VelocityEstimate::AlphaBeta if on("vel_beta") && !on("vel_alpha") => {
            return Err(StudyError::new(
                "plant.vel_beta",
                "needs vel_alpha (with vel_bandwidth both gains follow from it)",
            ))
        }
        VelocityEstimate::AlphaBeta if on("vel_alpha") && d("vel_alpha").support().1 >= 1.0 => {
            return Err(StudyError::new(
                "plant.vel_alpha",
                format!(
                    "must be below 1 (α = 1 trusts each reading fully, a marginally stable tracker); {} reaches {}",
                    d("vel_alpha"),
                    d("vel_alpha").support().1
                ),
            ))
        }
        VelocityEstimate::AlphaBeta
            if on("vel_beta")
                && d("vel_beta").support().1 >= 4.0 - 2.0 * d("vel_alpha").support().1 =>
        {
            return Err(StudyError::new(
                "plant.vel_beta",
                format!(
                    "must stay below 4 − 2·vel_alpha = {} for a stable tracker (reaches {})",
                    4.0 - 2.0 * d("vel_alpha").support().1,
                    d("vel_beta").support().1
                ),
            ))
        }
        VelocityEstimate::Levant if !on("vel_lipschitz") => {
            return Err(StudyError::new(
                "plant.vel_lipschitz",
                "the levant differentiator needs its Lipschitz constant L > 0 (a bound on |q̈|, rad/s²)",
            ))
        }
        VelocityEstimate::Observer if !on("vel_bandwidth") => {
            return Err(StudyError::new(
                "plant.vel_bandwidth",
                "the observer needs its bandwidth > 0, Hz",
            ))
        }
        _ => {}
    }
    if velocity != VelocityEstimate::Exact {
        for n in ["noise_qd1", "noise_qd2"] {
            if on(n) {
                return Err(StudyError::new(
                    format!("plant.{n}"),
                    format!(
                        "noise on a measured velocity; with velocity = \"{}\" put the noise on the positions (noise_q)",
                        velocity.name()
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// `delay` counts whole control periods, the same for every plant: a fraction or a
/// distribution (which has no integer kind, and would be rounded per plant) is refused.
fn whole_delay(d: &Dist, field: &str) -> Result<(), crate::study::dist::DistError> {
    let err = |message: String| crate::study::dist::DistError {
        field: field.to_string(),
        message,
    };
    match *d {
        Dist::Fixed(v) if v.fract() == 0.0 => Ok(()),
        Dist::Fixed(v) => Err(err(format!(
            "must be a whole number of control periods in 0..={MAX_DELAY} (got {v})"
        ))),
        _ => Err(err(format!(
            "must be a whole number of control periods in 0..={MAX_DELAY}, the same for every plant (got {d}: a distribution would be rounded per plant)"
        ))),
    }
}

/// The physical range of each perturbable parameter.
fn plant_range(name: &str, d: &Dist, field: &str) -> Result<(), StudyError> {
    let r = match name {
        "m1" | "m2" | "s1" | "s2" | "I1" | "I2" | "l1" | "l2" => {
            d.validate_range(field, 0.0, f64::INFINITY, false)
        }
        "payload" | "viscous1" | "viscous2" | "coulomb1" | "coulomb2" | "dist_amp1"
        | "dist_amp2" | "dist_freq1" | "dist_freq2" => {
            d.validate_range(field, 0.0, f64::INFINITY, true)
        }
        "e0_1" | "e0_2" => d.validate_range(field, -0.5, 0.5, true),
        "tau_max1" | "tau_max2" | "rate_max1" | "rate_max2" | "noise_q1" | "noise_q2"
        | "noise_qd1" | "noise_qd2" | "vel_cutoff" | "vel_beta" => {
            d.validate_range(field, 0.0, f64::INFINITY, true)
        }
        "vel_bandwidth" | "vel_lipschitz" if d.is_fixed() && d.inverse_cdf(0.5) == 0.0 => Ok(()),
        "vel_bandwidth" | "vel_lipschitz" => d.validate_range(field, 0.0, f64::INFINITY, false),
        "vel_alpha" if d.is_fixed() && d.inverse_cdf(0.5) == 0.0 => Ok(()),
        "vel_alpha" => d.validate_range(field, 0.0, 1.0, false),
        "counts1" | "counts2" if d.is_fixed() && d.inverse_cdf(0.5) == 0.0 => Ok(()),
        "counts1" | "counts2" => d.validate_range(field, 1.0, f64::INFINITY, true),
        "delay" => d
            .validate_range(field, 0.0, MAX_DELAY as f64, true)
            .and_then(|()| whole_delay(d, field)),
        "step_time" | "payload_carried" | "pick_time" | "drop_time" | "tone_rms1" | "tone_rms2" => {
            d.validate_range(field, 0.0, f64::INFINITY, true)
        }
        _ => d.validate_range(field, f64::MIN, f64::MAX, true),
    };
    r.map_err(|e| StudyError::new(e.field, e.message))
}
