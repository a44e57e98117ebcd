//! What `afsmc bench --effects` turns on: the cost of the digital implementation
//! against the ideal sampled loop, on the same plants in the same run.

use crate::control::ControllerKind;
use crate::model::digital::DigitalSpec;
use crate::sim::Batch;
use crate::study::Study;

/// Which loop the bench batch runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Effects {
    /// The paper-mc plants in continuous mode (the bench as before).
    None,
    /// The `studies/digital.toml` plants at its 10 kHz control rate, every effect off.
    Sampled,
    /// The same plants with every effect of `studies/digital.toml` on.
    Digital,
}

impl std::str::FromStr for Effects {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(Effects::None),
            "sampled" => Ok(Effects::Sampled),
            "digital" => Ok(Effects::Digital),
            _ => Err(format!(
                "--effects: unknown '{s}' (expected \"none\", \"sampled\" or \"digital\")"
            )),
        }
    }
}

/// `n` plants of the embedded `studies/digital.toml`, `steps` steps, its effects on or off.
pub fn digital_batch(
    n: usize,
    steps: u64,
    kind: ControllerKind,
    on: bool,
) -> anyhow::Result<Batch> {
    let study = Study::from_toml(include_str!("../../studies/digital.toml"))
        .map_err(|e| anyhow::anyhow!("embedded digital study: {e}"))?;
    super::study_batch(study, n, steps, kind, |p| {
        if !on {
            p.digital = DigitalSpec {
                noise_key: p.digital.noise_key,
                ..DigitalSpec::default()
            };
        }
    })
}
