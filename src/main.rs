//! The `afsmc` command line: glue over the library. `main` parses, `run` dispatches one
//! function per subcommand. Exit codes: 0 success, 1 error (one line, `afsmc: …`),
//! 2 usage error (clap), 3 a study whose specs failed is still exit 0 (the report says so).

use afsmc::backend::{self, BackendChoice};
use afsmc::run::study_out::SamplesFormat;
use afsmc::sim::cpu::Precision;
use afsmc::study::Study;
use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};

/// The study `afsmc run` uses when none is given (embedded: the binary is self-contained).
const DEFAULT_STUDY: (&str, &str) = (
    "studies/paper-mc.toml",
    include_str!("../studies/paper-mc.toml"),
);
const NOMINAL_STUDY: (&str, &str) = (
    "studies/paper-nominal.toml",
    include_str!("../studies/paper-nominal.toml"),
);

#[derive(Parser)]
#[command(
    name = "afsmc",
    version,
    about = "Robustness of the AFSMC controller over perturbed two-link arms"
)]
struct Cli {
    /// When another afsmc holds the output folder's lock (it is writing the same --out),
    /// wait for it to finish instead of failing at once.
    #[arg(long, global = true)]
    wait: bool,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(clap::Args, Clone)]
struct BackendArgs {
    /// Where to simulate: a GPU adapter when there is one (auto), or insist on one. The GPU
    /// computes in f32: with --precision f64, auto runs on the CPU and gpu is an error.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    backend: BackendChoice,
    /// Pick the GPU adapter whose name contains this text (see `afsmc devices`).
    #[arg(long)]
    adapter: Option<String>,
    /// Precision of the CPU backend: SIMD lanes of f32 (fastest: f32x16 where the build has
    /// AVX-512, f32x8 otherwise), scalar f32, or f64 (CPU only: `--backend auto` then runs on
    /// the CPU, `--backend gpu` is refused).
    #[arg(long, value_enum, default_value_t = PrecisionArg::Simd)]
    precision: PrecisionArg,
}

#[derive(clap::ValueEnum, Clone, Copy)]
enum PrecisionArg {
    Simd,
    F32,
    F64,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a Monte Carlo robustness study and write its report.
    Run {
        /// Study file (default: the embedded studies/paper-mc.toml).
        study: Option<PathBuf>,
        /// Output directory (default: runs/<study name>). Replaced as a whole at the end, and only if it is new, empty or an afsmc output with nothing added; locked while this command writes it (a second run into it fails, or waits with --wait).
        #[arg(long)]
        out: Option<PathBuf>,
        #[command(flatten)]
        backend: BackendArgs,
        /// Override the sample count.
        #[arg(long)]
        samples: Option<usize>,
        /// Override the seed.
        #[arg(long)]
        seed: Option<u64>,
        /// No progress output (the final summary, with its warnings, is still printed).
        #[arg(long)]
        quiet: bool,
        /// Samples of the step-size self-check (rerun in f64 at dt and dt/2; 0 skips it and
        /// the report says so).
        #[arg(long, default_value_t = afsmc::mc::step_check::RUN_SAMPLES)]
        step_check: usize,
        // Shards and resume.
        /// Run only shard K of N (0-based: a contiguous slice of the samples) and write a
        /// shard folder for `afsmc merge`; `auto` reads the Slurm array or Kubernetes
        /// Indexed Job variables.
        #[arg(long, value_name = "K/N|auto")]
        shard: Option<String>,
        /// The shard count for `--shard auto` (required with Kubernetes' JOB_COMPLETION_INDEX;
        /// with Slurm it makes the array task id the shard number).
        #[arg(long, value_name = "N")]
        shards: Option<usize>,
        /// Continue an interrupted run from the checkpoints in OUT.partial/.
        #[arg(long)]
        resume: bool,
        /// Samples per checkpoint chunk (default: about 2·10¹⁰ plant-steps per chunk).
        #[arg(long, value_name = "SAMPLES")]
        checkpoint_every: Option<usize>,
        /// Say what the run would take (samples.csv's size, peak memory, stepping time, from
        /// a short calibration run on the backend) and stop. A run of 10⁶ records or more
        /// says it anyway before it starts.
        #[arg(long)]
        estimate: bool,
        /// The table of samples: samples.csv, samples.parquet (typed columns, null for a
        /// missing value, the resolved study, seed, version and provenance in its metadata)
        /// or both.
        #[arg(long, default_value = "csv")]
        format: SamplesFormat,
    },
    /// The batched model as a function: run a study's controllers on the plants of a table of
    /// parameter rows (a SALib, OpenTURNS or Optuna design) and write one samples.csv row per
    /// row and controller. Row i is sample i of the study (its noise and phases), so the
    /// study's own rows give `afsmc run`'s samples.
    Simulate {
        /// Study file: the controllers, the horizon, the fixed parameters and the seed.
        study: PathBuf,
        /// CSV of parameter rows: a header of parameter names (samples.csv's, e.g. m1,m2,I1,
        /// in any order), one row per plant. Every parameter the study varies must be a
        /// column; the others keep the study's value.
        #[arg(long)]
        params: PathBuf,
        /// Output file, with samples.csv's columns (samples.columns.json describes them),
        /// written whole or not at all; default: standard output.
        #[arg(long)]
        out: Option<PathBuf>,
        #[command(flatten)]
        backend: BackendArgs,
    },
    /// One plant of a study's design alone, traced: a CSV of its time series (t, q, e, τ,
    /// s, θ̂, μ̂, the tip; SI units), in the arithmetic of a CPU batch (`simd`: the run a CPU
    /// study counted, to the bit).
    Trace {
        study: PathBuf,
        /// Sample id (samples.csv's `sample`).
        #[arg(long)]
        sample: usize,
        /// Noise replicate of the sample.
        #[arg(long, default_value_t = 0)]
        replicate: usize,
        /// Controller name (default: the study's first).
        #[arg(long)]
        controller: Option<String>,
        /// Trace every N-th step.
        #[arg(long, default_value_t = 1)]
        every: u64,
        #[arg(long, value_enum, default_value = "simd")]
        precision: PrecisionArg,
        /// Output file, written whole or not at all; default: standard output.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Merge shard folders of one study (from `afsmc run --shard`) into the output `afsmc
    /// run` writes for the whole study.
    Merge {
        /// Shard folders, or folders whose subfolders are shard folders.
        shards: Vec<PathBuf>,
        /// Output directory. Replaced as a whole at the end, and only if it is new, empty or an afsmc output with nothing added; locked while this command writes it (a second run into it fails, or waits with --wait).
        #[arg(long)]
        out: PathBuf,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
        /// The table of samples: samples.csv, samples.parquet (typed columns, null for a
        /// missing value, the resolved study, seed, version and provenance in its metadata)
        /// or both.
        #[arg(long, default_value = "csv")]
        format: SamplesFormat,
    },
    /// Tune the fuzzy and robust gains over a study's uncertainty set.
    Tune {
        /// Tune study file (a study plus a [tune] section), e.g. studies/tune-afsmc.toml.
        study: PathBuf,
        /// Output directory (default: runs/tune-<study name>). Replaced as a whole at the end, and only if it is new, empty or an afsmc output with nothing added; locked while this command writes it (a second run into it fails, or waits with --wait).
        #[arg(long)]
        out: Option<PathBuf>,
        #[command(flatten)]
        backend: BackendArgs,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
    },
    /// Reproduce the paper's section 4 (nominal case, five controllers) as a report.
    Reproduce {
        /// Study file (default: the embedded studies/paper-nominal.toml).
        study: Option<PathBuf>,
        /// The same as the positional STUDY (kept for older command lines).
        #[arg(long = "study", value_name = "STUDY", conflicts_with = "study")]
        study_flag: Option<PathBuf>,
        /// Output directory (report.md, report.html, summary.json, figures/). Replaced as a whole at the end, and only if it is new, empty or an afsmc output with nothing added; locked while this command writes it (a second run into it fails, or waits with --wait).
        #[arg(long)]
        out: PathBuf,
        /// Control rate of the sampled-mode chattering table, Hz.
        #[arg(long, default_value_t = 10000.0)]
        control_rate: f64,
    },
    /// Rerun a few samples at dt/2 and print the change of each headline metric.
    CheckStep {
        /// Study file (default: the embedded studies/paper-mc.toml).
        study: Option<PathBuf>,
        /// The same as the positional STUDY (kept for older command lines).
        #[arg(long = "study", value_name = "STUDY", conflicts_with = "study")]
        study_flag: Option<PathBuf>,
        /// How many samples (of the study's sampling) to check (≥ 1).
        #[arg(long, default_value_t = 4)]
        samples: usize,
    },
    /// List the GPU adapters wgpu sees and which one `auto` picks.
    Devices {
        /// Show which adapter `--adapter TEXT` would pick (the first whose name contains it).
        #[arg(long)]
        adapter: Option<String>,
    },
    /// Plant-steps per second of each backend side by side.
    Bench {
        /// Plant counts to run.
        #[arg(long, value_delimiter = ',', default_values_t = vec![100usize, 1000, 10000])]
        plants: Vec<usize>,
        /// RK4 steps per run.
        #[arg(long, default_value_t = 2000)]
        steps: u64,
        /// Controller law.
        #[arg(long, default_value = "afsmc")]
        controller: String,
        /// Backends to compare (cpu-simd, cpu-simd16, cpu-f32, cpu-f64, gpu, gpu@N: the kernel
        /// with N invocations per workgroup; gpu:C or gpu@N:C: C steps per dispatch).
        #[arg(long, value_delimiter = ',', default_values_t = vec!["cpu-simd".to_string(), "cpu-f32".to_string(), "gpu".to_string()])]
        backends: Vec<String>,
        /// Emit a JSON array of records instead of a table.
        #[arg(long)]
        json: bool,
        /// GPU adapter of the `gpu` backends: the first whose name contains this text.
        #[arg(long)]
        adapter: Option<String>,
        /// Repeat each measurement and keep the fastest.
        #[arg(long, default_value_t = 1)]
        repeat: usize,
        /// The loop benched: "none" (paper-mc, continuous), "sampled" (studies/digital.toml's
        /// plants at 10 kHz, ideal) or "digital" (the same with all its effects on).
        #[arg(long, default_value = "none")]
        effects: String,
        /// Also write a plot of plant-steps/s against N (STEM.png and STEM.svg).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Print the operations of one RK4 step of each law (counted by running the generic
        /// step on a counting scalar) and exit.
        #[arg(long)]
        ops: bool,
        /// Measure this machine's peak f32 FMA rate (one thread and all threads), the floor it
        /// sets for each law (its counted flop-equivalents per step), and the SIMD CPU path's
        /// fraction of it (at the first `--plants`, `--steps`, `--repeat`), then exit.
        #[arg(long)]
        floor: bool,
    },
}

fn main() {
    // SAFETY: called first, while the process has one thread; SIG_DFL is a valid action.
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let missing = backend::missing_cpu_features();
    if !missing.is_empty() {
        eprintln!(
            "afsmc: this binary was built for a CPU with {} (RUSTFLAGS='-C target-cpu=native' where it was built), which this CPU lacks; build it without that flag: the default build runs on every x86-64 and picks its SIMD instructions at start",
            missing.join(", ")
        );
        std::process::exit(1);
    }
    if let Err(e) = afsmc::real::Isa::detect() {
        eprintln!("afsmc: {e}");
        std::process::exit(1);
    }
    let cli = Cli::parse();
    quiet_mesa();
    afsmc::run::outdir::set_wait(cli.wait);
    let result = run(cli);
    interrupt::remove_runtime_dir();
    if let Err(e) = result {
        let chain: Vec<String> = e.chain().map(|c| c.to_string()).collect();
        eprintln!("afsmc: {}", chain.join(": "));
        std::process::exit(1);
    }
}

/// Mesa's GL/EGL probing prints "XDG_RUNTIME_DIR is invalid or not set" on a headless
/// machine; give it a private runtime directory so that line does not read like an error of
/// ours. Done first, while the process has one thread; the folder is removed at exit
/// (also on SIGINT/SIGTERM), so none pile up in the system's temp folder.
fn quiet_mesa() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let dir = std::env::temp_dir().join(format!("afsmc-runtime-{}", std::process::id()));
        if std::fs::create_dir_all(&dir).is_ok() {
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
            }
            interrupt::set_runtime_dir(&dir);
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.cmd {
        Cmd::Run {
            study,
            out,
            backend,
            samples,
            seed,
            quiet,
            step_check,
            shard,
            shards,
            resume,
            checkpoint_every,
            estimate,
            format,
        } => cmd_run(
            study.as_deref(),
            out,
            &backend,
            (samples, seed, estimate, format),
            quiet,
            step_check,
            (shard.as_deref(), shards, resume, checkpoint_every),
        ),
        Cmd::Simulate {
            study,
            params,
            out,
            backend,
        } => cmd_simulate(&study, &params, out.as_deref(), &backend),
        Cmd::Trace {
            study,
            sample,
            replicate,
            controller,
            every,
            precision: p,
            out,
        } => cmd_trace(
            &study,
            (sample, replicate, controller.as_deref()),
            every,
            precision(p),
            out.as_deref(),
        ),
        Cmd::Merge {
            shards,
            out,
            quiet,
            format,
        } => cmd_merge(&shards, &out, quiet, format),
        Cmd::Tune {
            study,
            out,
            backend,
            quiet,
        } => cmd_tune(&study, out, &backend, quiet),
        Cmd::Reproduce {
            study,
            study_flag,
            out,
            control_rate,
        } => cmd_reproduce(study.or(study_flag).as_deref(), &out, control_rate),
        Cmd::CheckStep {
            study,
            study_flag,
            samples,
        } => cmd_check_step(study.or(study_flag).as_deref(), samples),
        Cmd::Devices { adapter } => cmd_devices(adapter.as_deref()),
        Cmd::Bench {
            plants,
            steps,
            controller,
            backends,
            json,
            adapter,
            plot,
            ops,
            floor,
            repeat,
            effects,
        } => {
            if ops {
                cmd_ops()
            } else if floor {
                cmd_floor(plants.first().copied().unwrap_or(4096), steps, repeat)
            } else {
                cmd_bench(
                    &plants,
                    steps,
                    &controller,
                    &backends,
                    json,
                    adapter.as_deref(),
                    plot.as_deref(),
                    repeat,
                    &effects,
                )
            }
        }
    }
}

fn load_study(path: Option<&Path>, default: (&str, &str)) -> Result<Study> {
    let study = match path {
        Some(p) => Study::from_file(p).map_err(anyhow::Error::msg)?,
        None => Study::from_toml(default.1).map_err(|e| anyhow::anyhow!("{}: {e}", default.0))?,
    };
    for c in &study.controllers {
        if let afsmc::sim::stability::StepCheck::Warn(w) = study.step_check(c, &study.model) {
            eprintln!("afsmc: warning: [{}] {w}", c.name);
        }
    }
    for w in study.warnings() {
        eprintln!("afsmc: warning: {w}");
    }
    Ok(study)
}

/// `--precision f64` with `--backend gpu` is refused (before any work): the GPU computes in
/// f32.
fn check_precision(b: &BackendArgs) -> Result<()> {
    if matches!(
        (b.backend, b.precision),
        (BackendChoice::Gpu, PrecisionArg::F64)
    ) {
        bail!("--precision f64: the GPU backend computes in f32; --precision applies to the cpu backend");
    }
    Ok(())
}

/// Select the backend, warning when an option has no effect. `--precision f64` asks for
/// the CPU: `auto` then runs there (the GPU computes in f32).
fn select_backend(b: &BackendArgs) -> Result<Box<dyn afsmc::sim::Backend>> {
    check_precision(b)?;
    let choice = match (b.backend, b.precision) {
        (BackendChoice::Auto, PrecisionArg::F64) => {
            eprintln!(
                "afsmc: --precision f64: running on the CPU (the GPU backend computes in f32)"
            );
            BackendChoice::Cpu
        }
        (c, _) => c,
    };
    if matches!(choice, BackendChoice::Cpu) {
        if let Some(a) = &b.adapter {
            eprintln!("afsmc: warning: --adapter {a} is ignored on the CPU backend");
        }
    }
    let (be, notice) = backend::select(choice, b.adapter.as_deref(), precision(b.precision))?;
    if let Some(n) = notice {
        eprintln!("afsmc: {n}");
    }
    Ok(be)
}

fn precision(p: PrecisionArg) -> Precision {
    match p {
        PrecisionArg::Simd => Precision::simd(),
        PrecisionArg::F32 => Precision::F32,
        PrecisionArg::F64 => Precision::F64,
    }
}

fn cmd_simulate(path: &Path, params: &Path, out: Option<&Path>, b: &BackendArgs) -> Result<()> {
    check_precision(b)?;
    let mut study = load_study(Some(path), DEFAULT_STUDY)?;
    // The rows are the caller's: no Saltelli design columns.
    study.sensitivity = None;
    let text = std::fs::read_to_string(params)
        .with_context(|| format!("--params {}", params.display()))?;
    let rows = afsmc::mc::simulate::read_params(&study, &text)
        .map_err(|e| anyhow::anyhow!("--params {}: {e}", params.display()))?;
    study.samples = rows.len();
    let be = select_backend(b)?;
    let run = afsmc::mc::simulate::simulate(&study, rows, be.as_ref(), &|_, _| {})?;
    let csv = afsmc::results::samples::samples_csv(&study, &run);
    write_or_print(out, &csv)?;
    eprintln!(
        "afsmc: {} rows × {} controllers in {:.2} s on {}",
        run.samples(),
        study.controllers.len(),
        run.seconds,
        run.backend
    );
    Ok(())
}

fn cmd_trace(
    path: &Path,
    (sample, replicate, controller): (usize, usize, Option<&str>),
    every: u64,
    p: Precision,
    out: Option<&Path>,
) -> Result<()> {
    let study = load_study(Some(path), DEFAULT_STUDY)?;
    let names: Vec<&str> = study.controllers.iter().map(|c| c.name.as_str()).collect();
    let ci = match controller {
        None => 0,
        Some(c) => names.iter().position(|n| *n == c).ok_or_else(|| {
            anyhow::anyhow!("--controller: `{c}` is not one of {}", names.join(", "))
        })?,
    };
    let t = afsmc::run::replay::trace_sample(&study, sample, None, replicate, ci, p, every)
        .map_err(anyhow::Error::msg)?;
    let csv = afsmc::results::table::to_csv(&afsmc::results::table::trace_columns(&t.trace));
    write_or_print(out, &csv)?;
    if t.metrics.diverged {
        eprintln!("afsmc: the plant diverged; the trace ends before its first non-finite point");
    }
    Ok(())
}

/// `text` into `out` atomically, or to standard output.
fn write_or_print(out: Option<&Path>, text: &str) -> Result<()> {
    match out {
        Some(o) => afsmc::atomic::write_atomic_str(o, text)
            .with_context(|| format!("--out {}", o.display())),
        None => {
            use std::io::Write;
            let mut so = std::io::stdout().lock();
            so.write_all(text.as_bytes())?;
            Ok(so.flush()?)
        }
    }
}

fn cmd_run(
    path: Option<&Path>,
    out: Option<PathBuf>,
    b: &BackendArgs,
    (samples, seed, estimate, format): (Option<usize>, Option<u64>, bool, SamplesFormat),
    quiet: bool,
    step_check: usize,
    (shard, shards, resume, chunk): (Option<&str>, Option<usize>, bool, Option<usize>),
) -> Result<()> {
    check_precision(b)?;
    let mut study = load_study(path, DEFAULT_STUDY)?;
    if let Some(s) = seed {
        study.seed = s;
    }
    let n = samples.unwrap_or(study.samples);
    afsmc::run::plan::set_samples(&mut study, n).map_err(anyhow::Error::msg)?;
    if chunk == Some(0) {
        bail!("--checkpoint-every: must be ≥ 1");
    }
    let shard = match shard {
        None if shards.is_some() => bail!("--shards: only with --shard auto"),
        None => None,
        Some("auto") => Some(
            afsmc::run::plan::ShardId::from_env(shards, &|k| std::env::var(k).ok())
                .map_err(anyhow::Error::msg)?,
        ),
        Some(_) if shards.is_some() => bail!("--shards: only with --shard auto"),
        Some(s) => Some(s.parse().map_err(anyhow::Error::msg)?),
    };
    // A Sobol point count that is not a power of two loses its balance.
    if let Some(w) = afsmc::study::sampling_warning(&study, n) {
        eprintln!("afsmc: warning: {w}");
    }
    // What it will take: asked for, or a large run.
    let here = shard.map_or(n, |s| s.range(n).len());
    let records = afsmc::run::estimate::records(&study, here);
    let say_estimate = |be: &dyn afsmc::sim::Backend| -> Result<()> {
        let e = afsmc::run::estimate::estimate(&study, here, be)?;
        let avail = afsmc::run::estimate::available_memory();
        eprintln!("afsmc: {}", e.line(&be.name(), avail));
        Ok(())
    };
    if estimate {
        return say_estimate(select_backend(b)?.as_ref());
    }
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&study.name));
    let plan = afsmc::run::checkpoint::RunPlan {
        out: out.clone(),
        shard,
        resume,
        chunk,
        step_check,
        format,
    };
    // Before any work: --out usable, no partial run in the way.
    let staged = afsmc::run::checkpoint::prepare(&study, &plan)?;
    let be = select_backend(b)?;
    if records >= afsmc::run::estimate::ESTIMATE_ABOVE {
        say_estimate(be.as_ref())?;
    }
    let partial = afsmc::run::checkpoint::partial_dir(&out)?;
    let again = continue_command(shard);
    let total_chunks = afsmc::run::checkpoint::chunk_count(&study, &plan);
    let interrupted = |done: usize| {
        let kept = if total_chunks == 0 {
            format!(
                "this run writes no checkpoints (it is one chunk; --checkpoint-every N splits a long one), so nothing of it is kept; run it again: {again}"
            )
        } else {
            format!(
                "{done} of {total_chunks} checkpoint chunks are finished and kept in {}; to continue: {again} --resume",
                partial.display()
            )
        };
        format!(
            "\nafsmc: interrupted: {} was left as it was (the new run is not swapped in); {kept}\n",
            out.display()
        )
    };
    interrupt::on_interrupt(interrupted(0));
    let what = match shard {
        Some(s) => format!("{} shard {s} on {}", study.name, be.name()),
        None => format!("{} on {}", study.name, be.name()),
    };
    let bar = afsmc::run::progress::Bar::new(quiet, &what);
    let log = |m: &str| {
        if !quiet {
            bar.println(&format!("afsmc: {m}"))
        }
    };
    let done = afsmc::run::checkpoint::run_to_folder(
        &study,
        be.as_ref(),
        &plan,
        staged,
        &|d, t| bar.update(d, t),
        &log,
        &|e| match e {
            afsmc::run::checkpoint::RunEvent::Checkpoint { done, .. } => {
                interrupt::on_interrupt(interrupted(done))
            }
            afsmc::run::checkpoint::RunEvent::Committed => interrupt::on_interrupt(format!(
                "\nafsmc: interrupted after the new run was written: {} holds it, complete\n",
                out.display()
            )),
        },
    )
    .with_context(|| format!("writing {}", out.display()))?;
    bar.finish();
    if done.chunks_resumed > 0 {
        eprintln!(
            "afsmc: resumed: {} chunk(s) from the checkpoints, {} run now",
            done.chunks_resumed, done.chunks_run
        );
    }
    match (&done.summary, shard) {
        (Some(summary), _) => {
            // The summary is the result: printed with --quiet too (which silences progress only).
            println!(
                "{}",
                afsmc::report::study::console::console_summary(&study, summary)
            );
            println!("report: {}", out.join("report.html").display());
        }
        (None, Some(s)) => {
            if !quiet {
                let r = s.range(n);
                println!(
                    "shard {s}: samples {}..{} of {n} written to {} (merge with `afsmc merge`)",
                    r.start,
                    r.end,
                    out.display()
                );
            }
        }
        (None, None) => unreachable!("a whole run has a summary"),
    }
    Ok(())
}

/// This process's command line, quoted for a shell, without `--resume`, and with a
/// `--shard auto` (which reads the Slurm array's variables) replaced by the shard it
/// resolved to, so that the line works where it is printed.
fn continue_command(shard: Option<afsmc::run::plan::ShardId>) -> String {
    let args: Vec<String> = std::env::args().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < args.len() {
        let a = args[i].as_str();
        let next = args.get(i + 1).map(String::as_str);
        match (a, next) {
            ("--resume", _) => {}
            ("--shards", Some(_)) => i += 1,
            (a, _) if a.starts_with("--shards=") => {}
            ("--shard", Some("auto")) | ("--shard=auto", _) => {
                if let Some(s) = shard {
                    out.push(format!("--shard {s}"));
                }
                i += usize::from(a == "--shard");
            }
            _ => out.push(shell_word(a)),
        }
        i += 1;
    }
    out.join(" ")
}

/// A command-line word quoted for a POSIX shell when it needs it.
fn shell_word(a: &str) -> String {
    if !a.is_empty()
        && a.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,@+%".contains(c))
    {
        a.to_string()
    } else {
        format!("'{}'", a.replace('\'', "'\\''"))
    }
}

fn cmd_merge(shards: &[PathBuf], out: &Path, quiet: bool, format: SamplesFormat) -> Result<()> {
    let log = |m: &str| {
        if !quiet {
            eprintln!("afsmc: {m}")
        }
    };
    let (study, summary, what) = afsmc::run::checkpoint::merge(shards, out, format, &log)
        .with_context(|| format!("merge into {}", out.display()))?;
    if !quiet {
        println!("merged {what}");
        println!(
            "{}",
            afsmc::report::study::console::console_summary(&study, &summary)
        );
        println!("report: {}", out.join("report.html").display());
    }
    Ok(())
}

// Ctrl-C and SIGTERM: the prepared line, then exit.
#[path = "cli/interrupt.rs"]
mod interrupt;

fn cmd_tune(path: &Path, out: Option<PathBuf>, b: &BackendArgs, quiet: bool) -> Result<()> {
    check_precision(b)?;
    let ts = afsmc::tune::TuneStudy::from_file(path).map_err(anyhow::Error::msg)?;
    for w in ts.study.warnings() {
        eprintln!("afsmc: warning: {w}");
    }
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(format!("tune-{}", ts.study.name)));
    // Before the backend starts (tune checks again and stages the folder).
    afsmc::run::outdir::check_out(&out)?;
    let be = select_backend(b)?;
    let bar =
        afsmc::run::progress::Bar::new(quiet, &format!("tune {} on {}", ts.study.name, be.name()));
    let log = |m: &str| {
        if !quiet {
            bar.println(m)
        }
    };
    let r = afsmc::run::tune::tune(&ts, be.as_ref(), &out, &|d, t| bar.update(d, t), &log)
        .context("tuning failed")?;
    bar.finish();
    if !quiet {
        println!("report: {}", out.join("report.html").display());
    }
    if !r.winner_feasible {
        // Said even under --quiet: the run did not find what was asked for.
        eprintln!(
            "afsmc: tune: no candidate meets every constraint ({} evaluated): wrote the least-violating one as {}, not {} (exit {})",
            r.evaluated,
            out.join(r.study_file()).display(),
            afsmc::tune::TUNED_FILE,
            afsmc::tune::EXIT_INFEASIBLE
        );
        interrupt::remove_runtime_dir();
        std::process::exit(afsmc::tune::EXIT_INFEASIBLE);
    }
    if !quiet {
        println!("tuned study: {}", out.join(r.study_file()).display());
    }
    Ok(())
}

fn cmd_reproduce(path: Option<&Path>, out: &Path, control_rate: f64) -> Result<()> {
    let study = load_study(path, NOMINAL_STUDY)?;
    let r = afsmc::run::reproduce::reproduce(&study, out, control_rate)
        .with_context(|| format!("reproduce into {}", out.display()))?;
    println!("{r}");
    Ok(())
}

fn cmd_check_step(path: Option<&Path>, samples: usize) -> Result<()> {
    if samples == 0 {
        bail!("--samples: must be ≥ 1 (the number of samples to rerun at dt and dt/2)");
    }
    let study = load_study(path, DEFAULT_STUDY)?;
    let rows = afsmc::mc::step_check::check_step(&study, samples)?;
    println!(
        "step check of '{}': dt = {:e} s vs dt/2, {samples} sample(s), CPU f64",
        study.name, study.sim.dt,
    );
    println!(
        "{:<16} {:<36} {:>14} {:>14} {:>10}",
        "controller", "metric", "dt", "dt/2", "rel.change"
    );
    let mut worst = 0.0f64;
    for r in &rows {
        worst = worst.max(r.rel);
        println!(
            "{:<16} {:<36} {:>14.6e} {:>14.6e} {:>10.2e}",
            r.controller, r.metric, r.at_dt, r.at_half, r.rel
        );
    }
    let tol = afsmc::mc::step_check::STEP_TOL;
    println!(
        "largest relative change: {worst:.2e} ({}, tolerance {tol:.0e})",
        if worst <= tol {
            "converged at this dt"
        } else {
            "NOT converged: reduce sim.dt"
        }
    );
    Ok(())
}

fn cmd_devices(adapter: Option<&str>) -> Result<()> {
    let list = backend::list_adapters(adapter);
    if list.is_empty() {
        println!("no GPU adapter found (the CPU backend will be used)");
        return Ok(());
    }
    for (i, a) in list.iter().enumerate() {
        println!("{}{i}: {}", if a.picked { "* " } else { "  " }, a.describe);
    }
    println!("(* = the adapter --backend gpu uses; --backend auto uses it only when it is not a software (Cpu) adapter, and runs on the CPU otherwise)");
    Ok(())
}

// One argument per command-line option of `bench`.
#[allow(clippy::too_many_arguments)]
fn cmd_bench(
    plants: &[usize],
    steps: u64,
    controller: &str,
    backends: &[String],
    json: bool,
    adapter: Option<&str>,
    plot: Option<&Path>,
    repeat: usize,
    effects: &str,
) -> Result<()> {
    let kind: afsmc::control::ControllerKind = controller.parse().map_err(anyhow::Error::msg)?;
    let effects: afsmc::bench::Effects = effects.parse().map_err(anyhow::Error::msg)?;
    let recs = afsmc::bench::run_effects(
        plants,
        steps,
        kind,
        backends,
        adapter,
        repeat,
        effects,
        &|line| {
            if !json {
                eprintln!("{line}")
            }
        },
    )?;
    if json {
        println!("{}", serde_json::to_string_pretty(&recs)?);
    } else {
        println!("{}", afsmc::bench::table(&recs));
    }
    if let Some(stem) = plot {
        afsmc::render::plot::save(&afsmc::bench::scaling_figure(&recs), stem)?;
        eprintln!("afsmc: wrote {}.png and .svg", stem.display());
    }
    Ok(())
}

fn cmd_floor(n: usize, steps: u64, repeat: usize) -> Result<()> {
    use afsmc::bench::peak;
    use afsmc::control::ControllerKind;
    let threads = rayon::current_num_threads();
    let one = peak::peak_gflops(1);
    let all = peak::peak_gflops(threads);
    let lanes = afsmc::sim::cpu::Precision::simd().lanes();
    println!(
        "peak f32 FMA rate ({lanes} lanes): {one:.1} GFLOP/s on 1 thread, {all:.1} GFLOP/s on {threads}"
    );
    println!(
        "{:<10} {:>9} {:>16} {:>16} {:>9}",
        "law",
        "flop-eq",
        "floor steps/s",
        format!("f32x{lanes} steps/s"),
        "of floor"
    );
    for k in [
        ControllerKind::SmcFixed,
        ControllerKind::SmcFuzzy,
        ControllerKind::Afsmc,
    ] {
        let fe = peak::flop_equivalents(&afsmc::bench::opcount::ops_per_step(k)?);
        let floor = all * 1e9 / fe as f64;
        let rec = afsmc::bench::run_best_of(
            &[n],
            steps,
            k,
            // The widest lanes the build has (bench's `cpu-simd` alone is f32x8).
            &[if lanes == 16 {
                "cpu-simd16"
            } else {
                "cpu-simd"
            }
            .to_string()],
            None,
            repeat,
            &|_| {},
        )?;
        let got = rec[0].plant_steps_per_s;
        println!(
            "{:<10} {:>9} {:>16.3e} {:>16.3e} {:>8.1}%",
            k.name(),
            fe,
            floor,
            got,
            100.0 * got / floor
        );
    }
    println!(
        "(flop-eq: add, mul, div, sqrt as 1, sin/cos/sin_cos as {}, exp as {}; N = {n}, {steps} steps)",
        peak::SIN_COS_FLOPS,
        peak::EXP_FLOPS
    );
    Ok(())
}

fn cmd_ops() -> Result<()> {
    use afsmc::control::ControllerKind;
    println!("operations of one RK4 step (continuous mode: 4 law + plant evaluations, metrics)");
    println!(
        "{:<10} {:>6} {:>6} {:>6} {:>6} {:>5} {:>5} {:>7} {:>5} {:>7} {:>7}",
        "law", "add", "mul", "div", "sqrt", "sin", "cos", "sin_cos", "exp", "other", "flops"
    );
    for k in [
        ControllerKind::SmcFixed,
        ControllerKind::SmcFuzzy,
        ControllerKind::Afsmc,
    ] {
        let o = afsmc::bench::opcount::ops_per_step(k)?;
        println!(
            "{:<10} {:>6} {:>6} {:>6} {:>6} {:>5} {:>5} {:>7} {:>5} {:>7} {:>7}",
            k.name(),
            o.add,
            o.mul,
            o.div,
            o.sqrt,
            o.sin,
            o.cos,
            o.sincos,
            o.exp,
            o.other,
            o.flops()
        );
    }
    Ok(())
}
