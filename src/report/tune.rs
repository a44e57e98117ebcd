//! The report of a tune run (`afsmc tune`): one document (blocks of
//! [`crate::render::doc`]) rendered to `report.md` and a self-contained `report.html` by
//! [`crate::run::tune`], the Pareto figure as a plan, and the text of `tuned.toml`.

use crate::render::doc::{kv_table, Block};
use crate::render::plot::{Figure, Panel, Series, Style};
use crate::tune::{
    Axis, Candidate, Constraint, Criterion, Eval, Optimizer, Scale, Statistic, TuneResult,
    TuneStudy, ValidationSide,
};

/// Rows of the ranked table.
pub const TOP: usize = 20;

use crate::tune::spec::hz;

/// A gain or setting: four decimals without trailing zeros; scientific below 1e-3 or from 1e4.
fn g(x: f64) -> String {
    if !x.is_finite() {
        return if x > 0.0 {
            "∞".into()
        } else {
            format!("{x}")
        };
    }
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if (1e-3..1e4).contains(&a) {
        let s = format!("{x:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        format!("{x:.3e}")
    }
}

/// A value of a criterion in the run report's units: a metric statistic in its display
/// unit (mm, mrad, N·m, …), a failure probability in percent.
pub fn crit_val(c: &Criterion, x: f64) -> String {
    if !x.is_finite() {
        return "n/a".into();
    }
    match c.statistic {
        Statistic::Failure => format!("{} %", g(100.0 * x)),
        _ => crate::report::format::mval_u(&c.metric, x),
    }
}

/// A constraint's value in its criterion's units (a count for "no plant diverged").
fn constraint_val(c: &Constraint, x: f64) -> String {
    match c {
        Constraint::Max { criterion, .. } => crit_val(criterion, x),
        Constraint::NoDiverged => g(x),
    }
}

/// `runs` runs as plants: "1000 held-out plants × 2 noise replicates" with replicates,
/// "1000 held-out plants" without.
fn runs_label(study: &TuneStudy, runs: usize, what: &str) -> String {
    let r = study.study.replicates.max(1);
    if r > 1 {
        format!("{} {what} × {r} noise replicates", runs / r)
    } else {
        format!("{runs} {what}")
    }
}

/// The tuned study file: the base study with the winner's gains in `[controller]`.
pub fn tuned_toml(study: &TuneStudy, r: &TuneResult) -> String {
    let w = r.winner();
    let header = format!(
        "Tuned by `afsmc tune` from study '{}': candidate {} of {} (round {}), {} on {} (seed {}).\n\
         {}\nValidation on {} (seed {}): {}\nThe base study with the winner's gains in [controller]; [tune] removed.",
        r.study,
        w.id,
        r.candidates.len(),
        w.round,
        study.tune.objective.label(),
        runs_label(study, r.plants, "plants"),
        r.seed,
        match &w.eval {
            Some(e) => format!("objective {} ({})", crit_val(&study.tune.objective, e.objective), if e.feasible { "all constraints met" } else { "NOT feasible" }),
            None => "not evaluated".into(),
        },
        runs_label(study, r.validation.samples, "fresh plants"),
        r.validation.seed,
        r.validation.verdict
    );
    let name = format!("{} tuned", study.study.controllers[0].kind.name());
    study.study_toml_with(&name, &w.gains, &w.sensor, &header)
}

/// The Pareto figure ([`PARETO_STEM`]): the evaluated candidates on the search plants,
/// tracking against chattering and against effort.
pub fn pareto_figure(r: &TuneResult) -> Figure {
    let pick =
        |f: &dyn Fn(&Candidate) -> bool, a: &dyn Fn(&Eval) -> f64, b: &dyn Fn(&Eval) -> f64| {
            let mut xs = vec![];
            let mut ys = vec![];
            for c in r.candidates.iter().filter(|c| f(c)) {
                if let Some(e) = &c.eval {
                    xs.push(a(e));
                    ys.push(b(e));
                }
            }
            (xs, ys)
        };
    let w = r.winner;
    let stat = match r.settings.objective.statistic {
        Statistic::Failure => "p50".to_string(),
        s => s.name().to_string(),
    };
    // The tracking metric in its display unit (mm for task.pos.max), as in the tables.
    let metric = &r.settings.objective.metric;
    let (scale, unit) = crate::results::units::metric_unit(metric);
    let tr = if unit.is_empty() {
        format!("tracking: {stat}({metric})")
    } else {
        format!("tracking: {stat}({metric}), {unit}")
    };
    let mut panels = vec![];
    for (title, ylab, ysel) in [
        (
            "tracking vs chattering",
            format!("chattering: {stat}(tv), N·m/s"),
            &(|e: &Eval| e.chattering) as &dyn Fn(&Eval) -> f64,
        ),
        (
            "tracking vs effort",
            format!("effort: {stat}(tau.rms), N·m"),
            &(|e: &Eval| e.effort),
        ),
    ] {
        let mut p = Panel::new(title, tr.clone(), ylab);
        let tx = |e: &Eval| scale * e.tracking;
        let (x, y) = pick(&|c| c.eval.as_ref().is_some_and(|e| !e.feasible), &tx, ysel);
        p.series
            .push(Series::new("infeasible", x, y, Style::Points));
        let (x, y) = pick(&|c| c.feasible() && !c.pareto, &tx, ysel);
        p.series.push(Series::new("feasible", x, y, Style::Points));
        let (x, y) = pick(&|c| c.pareto, &tx, ysel);
        p.series.push(Series::new(
            "Pareto front (tracking, tv, effort)",
            x,
            y,
            Style::Points,
        ));
        let (x, y) = pick(&|c| c.id == w, &tx, ysel);
        p.series.push(Series::new("winner", x, y, Style::Points));
        panels.push(p);
    }
    let mut f = Figure::new("Candidates on the search plants", panels, 2);
    f.width = 1200;
    f.height = 520;
    f
}

/// A table of the report: a header and rows of cells (a document block, render/doc.rs).
struct Table {
    head: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl From<Table> for Block {
    fn from(t: Table) -> Block {
        Block::Table {
            head: t.head,
            rows: t.rows,
        }
    }
}

fn ranked_table(study: &TuneStudy, r: &TuneResult) -> Table {
    let t = &study.tune;
    let mut head: Vec<String> = vec!["rank".into(), "id".into(), "round".into()];
    head.extend(
        t.space
            .dims
            .iter()
            .filter(|d| d.axis.is_range())
            .map(|d| d.name.to_string()),
    );
    head.push(t.objective.label());
    head.extend(t.constraints.iter().map(|c| c.label()));
    head.extend([
        "feasible".into(),
        crate::tune::search::step_rule(&study.study).0.into(),
        "Pareto".into(),
    ]);
    let searched = t.space.searched();
    let rows = r
        .ranking
        .iter()
        .take(TOP)
        .enumerate()
        .filter_map(|(k, &i)| {
            let c = &r.candidates[i];
            let e = c.eval.as_ref()?;
            let mut row = vec![(k + 1).to_string(), c.id.to_string(), c.round.to_string()];
            row.extend(
                searched
                    .iter()
                    .map(|&d| study.tune.space.show(d, &c.x, &|v| g(v))),
            );
            row.push(crit_val(&t.objective, e.objective));
            row.extend(
                e.constraint_values
                    .iter()
                    .zip(&e.constraint_ok)
                    .zip(&t.constraints)
                    .map(|((v, ok), c)| {
                        format!("{}{}", constraint_val(c, *v), if *ok { "" } else { " ✗" })
                    }),
            );
            row.push(if e.feasible {
                "yes".into()
            } else {
                "no".into()
            });
            row.push(format!("{:.2}", c.step_h));
            row.push(if c.pareto {
                "●".into()
            } else {
                String::new()
            });
            Some(row)
        })
        .collect();
    Table { head, rows }
}

fn gains_table(study: &TuneStudy, r: &TuneResult) -> Table {
    let w = &r.winner().gains;
    let b = &r.base_gains;
    let f2 = |x: [f64; 2]| format!("[{}, {}]", g(x[0]), g(x[1]));
    let f5 = |x: &[f64]| {
        format!(
            "[{}]",
            x.iter().map(|v| g(*v)).collect::<Vec<_>>().join(", ")
        )
    };
    let searched: Vec<&str> = study
        .tune
        .space
        .dims
        .iter()
        .filter(|d| d.axis.is_range())
        .map(|d| d.name)
        .collect();
    let mark = |n: &str| {
        if searched.contains(&n) {
            " (searched)"
        } else {
            ""
        }
    };
    let rows = vec![
        vec![format!("Λ{}", mark("lambda")), f2(b.lambda), f2(w.lambda)],
        vec![format!("A{}", mark("A")), f2(b.a), f2(w.a)],
        vec![format!("γ{}", mark("gamma")), g(b.gamma), g(w.gamma)],
        vec![format!("ε{}", mark("eps")), g(b.eps), g(w.eps)],
        vec![format!("η{}", mark("eta")), g(b.eta), g(w.eta)],
        vec![format!("μ̂(0){}", mark("mu0")), g(b.mu0), g(w.mu0)],
        vec![
            format!("centres{}", mark("centre_scale")),
            f5(&b.centres),
            f5(&w.centres),
        ],
        vec![format!("σ{}", mark("sigma")), g(b.sigma), g(w.sigma)],
        vec![
            format!("θ0 (joint 1){}", mark("theta0")),
            f5(&b.theta0[0]),
            f5(&w.theta0[0]),
        ],
    ];
    Table {
        head: vec!["gain".into(), "base [controller]".into(), "tuned".into()],
        rows,
    }
}

fn validation_table(study: &TuneStudy, r: &TuneResult) -> Table {
    let v = &r.validation;
    let mut rows = vec![vec![
        study.tune.objective.label(),
        crit_val(&study.tune.objective, v.tuned.objective),
        crit_val(&study.tune.objective, v.base.objective),
    ]];
    for (k, c) in study.tune.constraints.iter().enumerate() {
        let cell = |s: &ValidationSide| {
            format!(
                "{}{}",
                constraint_val(c, s.constraint_values[k]),
                if s.constraint_ok[k] { "" } else { " ✗" }
            )
        };
        rows.push(vec![c.label(), cell(&v.tuned), cell(&v.base)]);
    }
    for (k, f) in v.tuned.failures.iter().enumerate() {
        let cell = |s: &ValidationSide| {
            let f = &s.failures[k];
            match &f.probability {
                Some(p) => format!(
                    "{}/{} = {:.4} [{:.4}, {:.4}]",
                    f.failures, p.n, p.p_hat, p.lo, p.hi
                ),
                None => format!("{}", f.failures),
            }
        };
        rows.push(vec![
            format!("P(fail: {})", f.label),
            cell(&v.tuned),
            cell(&v.base),
        ]);
    }
    rows.push(vec![
        format!(
            "{} (worst plant)",
            crate::tune::search::step_rule(&study.study).0
        ),
        format!("{:.2}", v.tuned.step_h),
        format!("{:.2}", v.base.step_h),
    ]);
    if v.tuned.control_rate != v.base.control_rate {
        let rate = |r: Option<f64>| r.map_or("—".into(), |x| format!("{} Hz", hz(x)));
        rows.push(vec![
            "control rate".into(),
            rate(v.tuned.control_rate),
            rate(v.base.control_rate),
        ]);
    }
    Table {
        head: vec!["on held-out plants".into(), "tuned".into(), "base".into()],
        rows,
    }
}

fn space_lines(study: &TuneStudy) -> Vec<String> {
    study
        .tune
        .space
        .dims
        .iter()
        .map(|d| match d.axis {
            Axis::Fixed { .. } if d.name == crate::tune::spec::RATE_DIM => {
                format!(
                    "{} = {} Hz (fixed)",
                    d.name,
                    hz(study.tune.space.control_rate[0])
                )
            }
            Axis::Fixed { .. } if d.name == "velocity" => {
                format!(
                    "{} = \"{}\" (fixed)",
                    d.name,
                    study.tune.space.velocity[0].name()
                )
            }
            Axis::Fixed { value } => format!("{} = {} (fixed)", d.name, g(value)),
            Axis::Choice { .. } if d.name == crate::tune::spec::RATE_DIM => {
                let rates: Vec<String> = study
                    .tune
                    .space
                    .control_rate
                    .iter()
                    .map(|&r| hz(r))
                    .collect();
                format!("{} ∈ {{{}}} Hz", d.name, rates.join(", "))
            }
            Axis::Choice { .. } => {
                let names: Vec<&str> = study.tune.space.velocity.iter().map(|v| v.name()).collect();
                format!("{} ∈ {{{}}}", d.name, names.join(", "))
            }
            Axis::Range { min, max, scale } => {
                format!(
                    "{} ∈ [{}, {}] ({})",
                    d.name,
                    g(min),
                    g(max),
                    if scale == Scale::Log { "log" } else { "linear" }
                )
            }
        })
        .collect()
}

/// The report's document, rendered to report.md and report.html; the Pareto figure is
/// [`PARETO_STEM`] (`fig_error`: why it could not be rendered).
pub fn report(study: &TuneStudy, r: &TuneResult, fig_error: Option<&str>) -> Vec<Block> {
    let mut o: Vec<Block> = Vec::new();
    intro(&mut o, study, r);
    search_section(&mut o, study, r);
    ranked_section(&mut o, study, r);
    pareto_section(&mut o, r, fig_error);
    gains_section(&mut o, study, r);
    validation_section(&mut o, study, r);
    heading(&mut o, 2, "Provenance");
    o.push(kv_table(r.provenance.rows()));
    o
}

/// A heading with an anchor made of its text.
fn heading(o: &mut Vec<Block>, lvl: u8, text: &str) {
    let id: String = text
        .chars()
        .map(|c| {
            if c.is_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect();
    o.push(Block::H(lvl, text.to_string(), id));
}

/// A paragraph.
fn para(o: &mut Vec<Block>, text: &str) {
    o.push(Block::P(text.to_string()));
}

/// A list.
fn list(o: &mut Vec<Block>, items: &[String]) {
    o.push(Block::List(items.to_vec()));
}

/// A table.
fn tab(o: &mut Vec<Block>, tb: Table) {
    o.push(tb.into());
}

/// The title and what was tuned, on what, how long.
fn intro(o: &mut Vec<Block>, study: &TuneStudy, r: &TuneResult) {
    let s = &study.study;
    heading(o, 1, &format!("Tuning '{}'", r.study));
    para(
        o,
        &format!(
            "{} {} controller, {} s at dt = {} s, {}; on {} sampled plants (seed {}, {}); backend {}, {:.1} s in all.",
            s.description,
            s.controllers[0].kind,
            s.sim.horizon,
            s.sim.dt,
            crate::report::format::mode_text(s),
            r.plants,
            r.seed,
            s.method,
            r.backend,
            r.seconds
        ),
    );
    para(
        o,
        &format!(
            "Every candidate runs on the same plants{}: common random numbers, so differences between candidates are differences of gains, not of plants or noise.{}",
            if s.has_noise() {
                " with the same measurement-noise streams"
            } else {
                ""
            },
            if s.replicates > 1 {
                format!(
                    " The {} runs are {} samples × {} noise replicates: every statistic is over plants and noise together.",
                    r.plants,
                    r.plants / s.replicates,
                    s.replicates
                )
            } else {
                String::new()
            }
        ),
    );
}

/// The section "Search": objective, constraints, space, design, the counts and the rounds.
fn search_section(o: &mut Vec<Block>, study: &TuneStudy, r: &TuneResult) {
    let t = &study.tune;
    heading(o, 2, "Search");
    let mut items = vec![format!(
        "Objective: minimise {} over the search plants (a diverged plant counts as +∞).",
        t.objective.label()
    )];
    items.extend(
        t.constraints
            .iter()
            .map(|c| format!("Constraint: {}", c.label())),
    );
    items.push(format!("Space: {}.", space_lines(study).join("; ")));
    let later = match t.optimizer {
        Optimizer::Lhs => format!(
            "{} refinement round(s) of {} candidates each in the bounding box of the best {:.1} % so far (padded by 10 %, never growing)",
            t.rounds - 1,
            t.refine_candidates,
            100.0 * t.keep
        ),
        Optimizer::Cmaes => format!(
            "{} CMA-ES generation(s) of λ = {} candidates (μ = {}, rank-one + rank-μ covariance updates, cumulative step-size adaptation) started at round 1's best candidate with σ0 = {} in the unit cube of the searched gains, offspring clipped into the cube and ranked with a penalty on the distance clipped",
            t.rounds - 1,
            t.refine_candidates,
            t.refine_candidates / 2,
            crate::tune::cmaes::SIGMA0
        ),
    };
    items.push(format!(
        "Optimizer: {} ({}).",
        t.optimizer.name(),
        match t.optimizer {
            Optimizer::Lhs => "Latin hypercube, then refinement in the elite box",
            Optimizer::Cmaes => "Latin hypercube, then CMA-ES",
        }
    ));
    items.push(format!(
        "Design: round 1 a Latin hypercube of {} candidates; {later}; all on the same {} plants (common random numbers), one batch of candidates × plants per round.",
        t.candidates,
        r.plants
    ));
    list(o, &items);
    let misses: Vec<String> = t
        .constraints
        .iter()
        .zip(&r.constraint_misses)
        .map(|(c, n)| format!("{n} miss {}", c.label()))
        .collect();
    para(
        o,
        &format!(
            "{} candidates drawn; {} excluded before running by the step bound ({} > {} on the worst sampled plant, λ_min(M) smallest; {}); {} evaluated; {} excluded by the constraints ({}); {} feasible.",
            r.candidates.len(),
            r.step_excluded,
            crate::tune::search::step_rule(&study.study).0,
            crate::tune::search::step_rule(&study.study).1,
            match study.study.sim.mode {
                crate::sim::Mode::Continuous => "continuous mode: the law in every RK4 stage, an accuracy bound",
                crate::sim::Mode::Sampled { .. } => "sampled mode: the control period's bound, above which the digital loop is likely unstable",
            },
            r.evaluated,
            r.constraint_excluded,
            if misses.is_empty() { "none".into() } else { misses.join(", ") },
            r.evaluated - r.constraint_excluded
        ),
    );
    // A CMA-ES run adds the step size each generation was drawn with.
    let cma = t.optimizer == Optimizer::Cmaes;
    let mut head: Vec<String> = [
        "round",
        "drawn",
        "step-excluded",
        "evaluated",
        "feasible",
        "best feasible objective",
    ]
    .map(String::from)
    .to_vec();
    if cma {
        head.push("CMA-ES σ".into());
    }
    head.push("s".into());
    let rows = r
        .rounds
        .iter()
        .map(|x| {
            let mut row = vec![
                x.round.to_string(),
                x.drawn.to_string(),
                x.step_excluded.to_string(),
                x.evaluated.to_string(),
                x.feasible.to_string(),
                crit_val(&t.objective, x.best_objective),
            ];
            if cma {
                row.push(x.sigma.map_or("— (Latin hypercube)".into(), g));
            }
            row.push(format!("{:.1}", x.seconds));
            row
        })
        .collect();
    tab(o, Table { head, rows });
}

/// The section "Ranked candidates".
fn ranked_section(o: &mut Vec<Block>, study: &TuneStudy, r: &TuneResult) {
    heading(o, 2, &format!("Ranked candidates (top {TOP})"));
    tab(o, ranked_table(study, r));
    if !r.winner_feasible {
        para(o, "WARNING: no candidate met every constraint; the winner below is the least-violating candidate.");
    }
}

/// The section "Pareto front".
fn pareto_section(o: &mut Vec<Block>, r: &TuneResult, fig_error: Option<&str>) {
    heading(o, 2, "Pareto front: tracking vs chattering vs effort");
    para(
        o,
        &format!(
            "{} candidates are non-dominated in (tracking, chattering tv, effort tau.rms) among the evaluated candidates with no diverged plant.",
            r.candidates.iter().filter(|c| c.pareto).count()
        ),
    );
    o.push(Block::Fig(PARETO_STEM.into()));
    if let Some(e) = fig_error {
        o.push(Block::Note(format!(
            "The figure could not be rendered: {e}."
        )));
    }
}

/// The section "Chosen gains".
fn gains_section(o: &mut Vec<Block>, study: &TuneStudy, r: &TuneResult) {
    heading(o, 2, "Chosen gains");
    tab(o, gains_table(study, r));
    para(
        o,
        &if r.winner_feasible {
            format!(
                "Written as a ready-to-run study: {f} (run it with `afsmc run {f}`).",
                f = r.study_file()
            )
        } else {
            format!(
                "No candidate met every constraint: the least-violating one is written as {} (not tuned.toml), and `afsmc tune` exits with code {}.",
                r.study_file(),
                crate::tune::EXIT_INFEASIBLE
            )
        },
    );
}

/// The section "Validation": the verdict, the table, the paired difference, the warnings.
fn validation_section(o: &mut Vec<Block>, study: &TuneStudy, r: &TuneResult) {
    let t = &study.tune;
    heading(
        o,
        2,
        &format!(
            "Validation on {} (seed {})",
            runs_label(study, r.validation.samples, "held-out plants"),
            r.validation.seed
        ),
    );
    para(o, &r.validation.verdict);
    tab(o, validation_table(study, r));
    if let Some(d) = &r.validation.difference {
        let mu = |x: f64| crate::report::format::mval_u(&t.objective.metric, x);
        let p_is = |x: f64| {
            let v = crate::report::format::pval(x);
            if v.starts_with('<') {
                format!("p {v}")
            } else {
                format!("p = {v}")
            }
        };
        para(
            o,
            &format!(
                "Paired difference of {} (tuned − base) over {} plants where neither diverged{}: mean {}, sd {}, 95 % CI [{}, {}], {}; the tuned gains are better on {:.1} % of them. {}",
                t.objective.metric,
                d.n,
                if study.study.replicates > 1 {
                    " (each plant's mean over its noise replicates)"
                } else {
                    ""
                },
                mu(d.mean),
                mu(d.sd),
                mu(d.ci95[0]),
                mu(d.ci95[1]),
                p_is(d.p_value),
                100.0 * d.frac_first_smaller,
                if study.study.replicates > 1 {
                    "Failure probabilities carry Korn–Graubard 95 % intervals (the plant as the unit)."
                } else {
                    "Failure probabilities carry exact (Clopper–Pearson) 95 % intervals."
                }
            ),
        );
    }
    for w in &r.validation.warnings {
        para(o, &format!("Warning: {w}"));
    }
}

/// The stem of the Pareto figure (`figures/pareto.png|svg`).
pub const PARETO_STEM: &str = "pareto";
