//! The study written back as TOML with every default filled in ([`Study::resolved_toml`]).

use super::{NamedController, Study, OPTIONAL_PARAMS, PARAMS};
use crate::control::NSETS;
use crate::model::digital::VelocityEstimate;
use crate::model::kinematics::Trajectory;
use crate::model::Gravity;
use crate::sim::Mode;
use crate::study::scenario;

impl Study {
    /// The study written back as TOML with every value resolved (defaults filled in), so a
    /// run can be repeated exactly.
    pub fn resolved_toml(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let f2 = |x: [f64; 2]| format!("[{:?}, {:?}]", x[0], x[1]);
        let f5 = |x: [f64; NSETS]| {
            format!(
                "[{}]",
                x.iter()
                    .map(|v| format!("{v:?}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        };
        let _ = writeln!(s, "# Resolved study: every default filled in.");
        let _ = writeln!(s, "name = {:?}", self.name);
        let _ = writeln!(s, "description = {:?}\n", self.description);
        let _ = writeln!(
            s,
            "[sim]\nhorizon = {:?}\ndt = {:?}",
            self.sim.horizon, self.sim.dt
        );
        match self.sim.mode {
            Mode::Continuous => {
                let _ = writeln!(s, "mode = \"continuous\"");
            }
            Mode::Sampled { .. } => {
                let _ = writeln!(
                    s,
                    "mode = \"sampled\"\ncontrol_rate = {:?}",
                    self.sim.control_rate.unwrap_or(0.0)
                );
            }
        }
        let _ = writeln!(
            s,
            "divergence_error = {:?}\ndivergence_rate = {:?}\nsingularity_threshold = {:?}\n",
            self.sim.bounds.e_max, self.sim.bounds.ed_max, self.sim.singularity_threshold
        );
        match &self.trajectory {
            Trajectory::Cosine(p) => {
                let _ = writeln!(
                    s,
                    "[reference]\ncx = {:?}\nax = {:?}\nwx = {:?}\nphx = {:?}\ncy = {:?}\nay = {:?}\nwy = {:?}\nphy = {:?}\n",
                    p.cx, p.ax, p.wx, p.phx, p.cy, p.ay, p.wy, p.phy
                );
            }
            t => {
                let _ = writeln!(s, "{}", scenario::resolved_reference(t));
            }
        }
        let m = &self.model;
        let _ = writeln!(
            s,
            "[model]\nm1 = {:?}\nm2 = {:?}\nl1 = {:?}\nl2 = {:?}\ns1 = {:?}\ns2 = {:?}\nI1 = {:?}\nI2 = {:?}\ng = {:?}\ngravity = \"{}\"\n",
            m.m1, m.m2, m.l1, m.l2, m.s1, m.s2, m.i1, m.i2, m.g, gravity_name(m.gravity)
        );
        let _ = writeln!(s, "[plant]");
        for (j, (name, what, unit)) in PARAMS.iter().enumerate() {
            // Unset: a tracker setting at 0, a link length at the model's.
            let unset = match *name {
                "l1" | "l2" => {
                    let model = if *name == "l1" { m.l1 } else { m.l2 };
                    self.dists[j].is_fixed() && self.dists[j].inverse_cdf(0.5) == model
                }
                _ => !self.param_on(name),
            };
            if OPTIONAL_PARAMS.contains(name) && unset {
                continue;
            }
            let _ = writeln!(s, "{name} = {}    # {what}, {unit}", self.dists[j]);
        }
        let _ = writeln!(
            s,
            "coulomb_vs = {:?}\ngravity = \"{}\"",
            self.coulomb_vs,
            gravity_name(self.plant_gravity)
        );
        if self.velocity != VelocityEstimate::Exact {
            let _ = writeln!(s, "velocity = \"{}\"", self.velocity.name());
        }
        if let Some(t) = &self.tones {
            let _ = writeln!(
                s,
                "tones = {{ count = {}, band = [{:?}, {:?}], slope = {:?} }}",
                t.count, t.band[0], t.band[1], t.slope
            );
        }
        let _ = writeln!(s);
        // `options`: write the adaptation options and estimator settings (only when set, so a
        // study without them resolves as before). With `[[compare]]` entries the
        // `[controller]` block leaves them out: a compare inherits every unset key from
        // `[controller]`, and these are each entry's own.
        let write_ctrl = |s: &mut String, c: &NamedController, options: bool| {
            let g = &c.gains;
            let options: String = g
                .adaptation_options()
                .iter()
                .filter(|(_, v)| options && *v != 0.0)
                .map(|(k, v)| format!("{k} = {v:?}\n"))
                .chain(c.sensor.iter().filter(|_| options).map(|&(k, v)| {
                    if k == "velocity" {
                        format!(
                            "velocity = \"{}\"\n",
                            crate::model::digital::VelocityEstimate::of_code(v).name()
                        )
                    } else {
                        format!("{k} = {v:?}\n")
                    }
                }))
                .collect();
            let _ = writeln!(
                s,
                "name = {:?}\nkind = \"{}\"\nlambda = {}\nA = {}\nK = {}\ncentres = {}\nsigma = {:?}\ntheta0 = [{}, {}]\neta = {:?}\ngamma = {:?}\neps = {:?}\nmu0 = {:?}\n{options}",
                c.name,
                c.kind,
                f2(g.lambda),
                f2(g.a),
                f2(g.k),
                f5(g.centres),
                g.sigma,
                f5(g.theta0[0]),
                f5(g.theta0[1]),
                g.eta,
                g.gamma,
                g.eps,
                g.mu0
            );
        };
        let _ = writeln!(s, "[controller]");
        let compared = self.controllers.len() > 1;
        write_ctrl(&mut s, &self.controllers[0], !compared);
        if compared {
            for c in &self.controllers {
                let _ = writeln!(s, "[[compare]]");
                write_ctrl(&mut s, c, true);
            }
        }
        let method = self.method.to_string();
        match &self.sensitivity {
            None => {
                let _ = writeln!(
                    s,
                    "[monte_carlo]\nsamples = {}\nseed = {}\nmethod = \"{method}\"{}\n",
                    self.samples,
                    self.seed,
                    self.replicates_line()
                );
            }
            Some(sp) => {
                let _ = writeln!(
                    s,
                    "[monte_carlo]\nseed = {}{}\n\n{}",
                    self.seed,
                    self.replicates_line(),
                    sp.to_toml()
                );
            }
        }
        for sp in &self.specs {
            let _ = writeln!(s, "[[spec]]\nmetric = {:?}", sp.metric);
            // Either bound or both.
            for (k, b) in [("min", sp.min), ("max", sp.max)] {
                if let Some(b) = b {
                    let _ = writeln!(s, "{k} = {b:?}");
                }
            }
            let _ = writeln!(s, "label = {:?}", sp.label);
            // Only when set, so that studies without a verdict resolve as before.
            if let Some(p) = sp.max_probability {
                let _ = writeln!(
                    s,
                    "max_probability = {p:?}\nconfidence = {:?}",
                    sp.confidence
                );
            }
            if let Some(c) = &sp.subset {
                let _ = writeln!(
                    s,
                    "estimate = \"subset\"\np0 = {:?}\nsamples_per_level = {}\nmax_levels = {}\nseed = {}",
                    c.p0, c.samples_per_level, c.max_levels, c.seed
                );
            }
            s.push('\n');
        }
        let _ = writeln!(
            s,
            "[report]\nheadline = {:?}\nworst = {}\ntrace_every = {}",
            self.headline, self.worst, self.trace_every
        );
        s
    }

    /// `\nnoise_replicates = R` when the study has replicates (nothing otherwise, so a study
    /// without them resolves as before).
    fn replicates_line(&self) -> String {
        if self.replicates > 1 {
            format!("\nnoise_replicates = {}", self.replicates)
        } else {
            String::new()
        }
    }
}

fn gravity_name(g: Gravity) -> &'static str {
    match g {
        Gravity::Physical => "physical",
        Gravity::PaperEq31 => "paper-eq31",
    }
}
