//! `afsmc._afsmc`: the Rust half of the Python module. It holds a parsed study
//! ([`PyStudy`]), runs a study into an output folder ([`run`]), runs the batched model on a
//! caller's parameter matrix ([`simulate`]) and replays one plant with a trace ([`trace`]).
//! Tables come back as `(name, array)` pairs, each numpy array taking over the Rust `Vec`
//! (no copy); python/afsmc/__init__.py makes them DataFrames.
//!
//! Every long call runs on a worker thread while the calling thread, without the GIL, waits
//! for it in steps of 0.1 s: between them it reports progress to a Python callable and looks
//! for signals, so Ctrl-C raises `KeyboardInterrupt` after at most one pack of plants
//! (`afsmc::sim::stop`). A study or argument the library refuses raises `StudyError` with the
//! CLI's one-line message.

use afsmc::backend::BackendChoice;
use afsmc::results::table::{Column, Values};
use afsmc::sim::cpu::Precision;
use afsmc::sim::{Backend, SimError};
use afsmc::study::{Study, PARAMS};
use numpy::{PyArray1, PyReadonlyArray2};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::PyList;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

create_exception!(
    _afsmc,
    StudyError,
    PyException,
    "A study file, parameter table or argument that afsmc refuses, with the CLI's one-line message."
);

fn study_error(e: impl std::fmt::Display) -> PyErr {
    StudyError::new_err(e.to_string())
}

/// A parsed and validated study file.
#[pyclass(frozen, name = "Study", module = "afsmc")]
struct PyStudy {
    inner: Study,
}

#[pymethods]
impl PyStudy {
    /// Read and validate a study file (TOML).
    #[staticmethod]
    fn from_file(path: PathBuf) -> PyResult<Self> {
        Ok(PyStudy {
            inner: Study::from_file(&path).map_err(study_error)?,
        })
    }

    /// Parse and validate a study from its TOML text.
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        Ok(PyStudy {
            inner: Study::from_toml(text).map_err(study_error)?,
        })
    }

    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// `[monte_carlo] samples`.
    #[getter]
    fn samples(&self) -> usize {
        self.inner.samples
    }

    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }

    /// `[monte_carlo] noise_replicates` (1 without replicates).
    #[getter]
    fn replicates(&self) -> usize {
        self.inner.replicates.max(1)
    }

    /// The controllers' names, in the study's order.
    #[getter]
    fn controllers(&self) -> Vec<String> {
        self.inner
            .controllers
            .iter()
            .map(|c| c.name.clone())
            .collect()
    }

    /// Every plant parameter, in the sample matrix's order.
    #[getter]
    fn parameters(&self) -> Vec<&'static str> {
        PARAMS.iter().map(|p| p.0).collect()
    }

    /// The parameters the study varies (the columns `simulate` needs).
    #[getter]
    fn varying(&self) -> Vec<&'static str> {
        self.inner.varying().iter().map(|&j| PARAMS[j].0).collect()
    }

    /// The distribution of each varying parameter: `(name, kind, arguments)` with kind
    /// `unif` (lo, hi), `norm` (mean, sd), `truncnorm` (lo, hi, mean, sd) or `lognorm`
    /// (mean and sd of the logarithm): SALib's names and argument order.
    fn distributions(&self) -> Vec<(&'static str, &'static str, Vec<f64>)> {
        use afsmc::study::dist::Dist;
        self.inner
            .varying()
            .iter()
            .map(|&j| {
                let (kind, args) = match self.inner.dists[j] {
                    Dist::Fixed(v) => ("unif", vec![v, v]),
                    Dist::Uniform { lo, hi } => ("unif", vec![lo, hi]),
                    Dist::Normal {
                        mean,
                        sd,
                        min: None,
                        max: None,
                    } => ("norm", vec![mean, sd]),
                    Dist::Normal { mean, sd, min, max } => (
                        "truncnorm",
                        vec![
                            min.unwrap_or(f64::NEG_INFINITY),
                            max.unwrap_or(f64::INFINITY),
                            mean,
                            sd,
                        ],
                    ),
                    Dist::LogNormal { median, sigma } => ("lognorm", vec![median.ln(), sigma]),
                };
                (PARAMS[j].0, kind, args)
            })
            .collect()
    }

    /// The study's own design of `n` samples (default `samples`; a `[sensitivity]` study's
    /// Saltelli design has its own size): one row per sample, the columns `varying`. What
    /// `simulate` takes to rerun the study's plants.
    #[pyo3(signature = (n=None))]
    fn design<'py>(
        &self,
        py: Python<'py>,
        n: Option<usize>,
    ) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let s = &self.inner;
        let n = match (&s.sensitivity, n) {
            (Some(sp), Some(m)) if m != sp.design_size(&s.dists) => {
                return Err(study_error(format!(
                    "n: a [sensitivity] study's design has N·(d + 2) = {} rows",
                    sp.design_size(&s.dists)
                )))
            }
            (Some(sp), _) => sp.design_size(&s.dists),
            (None, n) => n.unwrap_or(s.samples),
        };
        if n == 0 || n > afsmc::study::spec::MAX_SAMPLES {
            return Err(study_error(format!(
                "n: must be 1 to {}",
                afsmc::study::spec::MAX_SAMPLES
            )));
        }
        let cols = s.varying();
        let rows: Vec<Vec<f64>> = afsmc::mc::rows_in(s, n, 0..n)
            .into_iter()
            .map(|r| cols.iter().map(|&j| r[j]).collect())
            .collect();
        numpy::PyArray2::from_vec2(py, &rows).map_err(study_error)
    }

    /// What the CLI prints as warnings when it loads the study (a step size near the
    /// stability limit, options without effect).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        let s = &self.inner;
        let mut w: Vec<String> = s
            .controllers
            .iter()
            .filter_map(|c| match s.step_check(c, &s.model) {
                afsmc::sim::stability::StepCheck::Warn(w) => Some(format!("[{}] {w}", c.name)),
                _ => None,
            })
            .collect();
        w.extend(s.warnings());
        w
    }

    /// The study with every default filled in (study.resolved.toml).
    fn resolved_toml(&self) -> String {
        self.inner.resolved_toml()
    }

    /// samples.columns.json's text: each column's unit and meaning.
    fn columns_json(&self) -> PyResult<String> {
        afsmc::results::columns::samples_columns_json(&self.inner).map_err(study_error)
    }

    fn __repr__(&self) -> String {
        format!(
            "Study({:?}: {} samples, seed {}, controllers {:?})",
            self.inner.name,
            self.inner.samples,
            self.inner.seed,
            self.controllers()
        )
    }
}

/// The backend a call names: `auto`, `cpu` or `gpu`, in precision `simd`, `f32` or `f64`
/// (the CPU's; the GPU computes in f32). Returns it and the notice the CLI would print.
fn backend(name: &str, precision: &str) -> Result<(Box<dyn Backend>, Option<String>), String> {
    let choice = match name {
        "auto" => BackendChoice::Auto,
        "cpu" => BackendChoice::Cpu,
        "gpu" => BackendChoice::Gpu,
        _ => return Err(format!("backend: `{name}` is not auto, cpu or gpu")),
    };
    let p = precision_of(precision)?;
    let choice = match (choice, p) {
        (BackendChoice::Gpu, Precision::F64) => {
            return Err(
                "precision: the GPU backend computes in f32; f64 is the cpu backend's".into(),
            )
        }
        // f64 asks for the CPU.
        (BackendChoice::Auto, Precision::F64) => BackendChoice::Cpu,
        (c, _) => c,
    };
    afsmc::backend::select(choice, None, p).map_err(|e| format!("backend: {e:#}"))
}

/// The CPU precision a call names: `simd`, `f32` or `f64`.
fn precision_of(name: &str) -> Result<Precision, String> {
    match name {
        "simd" => Ok(Precision::simd()),
        "f32" => Ok(Precision::F32),
        "f64" => Ok(Precision::F64),
        _ => Err(format!("precision: `{name}` is not simd, f32 or f64")),
    }
}

/// Progress of the worker: plant-steps done and the total.
type Report<'a> = &'a (dyn Fn(u64, u64) + Sync);

/// Run `work` on a worker thread while this thread, without the GIL, waits for it: every
/// 0.1 s it calls `progress(done, total)` (if given) and checks for signals. On
/// `KeyboardInterrupt` (or an exception from `progress`) it asks the batch to stop, waits
/// for the worker and raises. The worker's error is a `StudyError`.
fn detached<T: Send>(
    py: Python<'_>,
    progress: Option<&Bound<'_, PyAny>>,
    work: impl FnOnce(Report) -> Result<T, String> + Send,
) -> PyResult<T> {
    let done = AtomicU64::new(0);
    let total = AtomicU64::new(0);
    let (tx, rx) = std::sync::mpsc::channel::<()>();
    // Waited on without the GIL, which needs it shareable.
    let rx = std::sync::Mutex::new(rx);
    std::thread::scope(|s| {
        let worker = s.spawn(|| {
            // Dropped when the work ends, panicking or not: the waiting thread then wakes.
            let _finished = tx;
            work(&|d, t| {
                done.store(d, Ordering::Relaxed);
                total.store(t, Ordering::Relaxed);
            })
        });
        let stop = |e: PyErr| {
            afsmc::sim::stop::request();
            while !worker.is_finished() {
                std::thread::sleep(Duration::from_millis(5));
            }
            afsmc::sim::stop::clear();
            e
        };
        loop {
            let ended = py.detach(|| {
                matches!(
                    rx.lock()
                        .expect("only this thread waits")
                        .recv_timeout(Duration::from_millis(100)),
                    Err(std::sync::mpsc::RecvTimeoutError::Disconnected)
                )
            });
            if let Some(cb) = progress {
                let (d, t) = (done.load(Ordering::Relaxed), total.load(Ordering::Relaxed));
                if let Err(e) = cb.call1((d, t)) {
                    return Err(stop(e));
                }
            }
            if ended {
                break;
            }
            if let Err(e) = py.check_signals() {
                return Err(stop(e));
            }
        }
        match worker.join() {
            Ok(r) => r.map_err(study_error),
            Err(_) => Err(pyo3::exceptions::PyRuntimeError::new_err(
                "afsmc: the batch panicked (a bug: please report it with the study)",
            )),
        }
    })
}

fn sim_error(e: SimError) -> String {
    match e {
        SimError::Invalid(m) => m,
        e => e.to_string(),
    }
}

/// Typed columns as `(name, array)` pairs: numpy arrays that take over the `Vec`s (text as
/// a list of str).
fn columns_to_py<'py>(py: Python<'py>, cols: Vec<Column>) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for c in cols {
        let values: Bound<'py, PyAny> = match c.values {
            Values::Text(v) => PyList::new(py, v)?.into_any(),
            Values::Int(v) => PyArray1::from_vec(py, v).into_any(),
            Values::Bool(v) => PyArray1::from_vec(py, v).into_any(),
            Values::Float(v) => PyArray1::from_vec(py, v).into_any(),
        };
        out.append((c.name, values))?;
    }
    Ok(out)
}

/// Run `study` (as `afsmc run`: the step-size check, the replays, the report) into the
/// folder `out`; `resume` continues an interrupted run's checkpoints (`OUT.partial`);
/// `format`: the table of samples as `csv`, `parquet` or `both`.
/// Returns the console summary and the backend's notice, if any.
#[pyfunction]
#[pyo3(signature = (study, out, samples=None, seed=None, backend="auto", precision="simd", step_check=afsmc::mc::step_check::RUN_SAMPLES, resume=false, format="csv", progress=None))]
#[allow(clippy::too_many_arguments)]
fn run(
    py: Python<'_>,
    study: &PyStudy,
    out: PathBuf,
    samples: Option<usize>,
    seed: Option<u64>,
    backend: &str,
    precision: &str,
    step_check: usize,
    resume: bool,
    format: &str,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<(String, Option<String>)> {
    let mut study = study.inner.clone();
    if let Some(s) = seed {
        study.seed = s;
    }
    let n = samples.unwrap_or(study.samples);
    afsmc::run::plan::set_samples(&mut study, n)
        .map_err(|e| study_error(e.replace("--samples", "samples")))?;
    let plan = afsmc::run::checkpoint::RunPlan {
        out,
        shard: None,
        resume,
        chunk: None,
        step_check,
        format: format.parse().map_err(study_error)?,
    };
    let (be_name, precision) = (backend.to_string(), precision.to_string());
    detached(py, progress, move |report| {
        let staged =
            afsmc::run::checkpoint::prepare(&study, &plan).map_err(|e| format!("out: {e:#}"))?;
        let (be, notice) = self::backend(&be_name, &precision)?;
        let done = afsmc::run::checkpoint::run_to_folder(
            &study,
            be.as_ref(),
            &plan,
            staged,
            report,
            &|_| {},
            &|_| {},
        )
        .map_err(|e| format!("{e:#}"))?;
        let summary = done.summary.expect("a whole run has a summary");
        Ok((
            afsmc::report::study::console::console_summary(&study, &summary),
            notice,
        ))
    })
}

/// Row `i`'s values of the parameters `cols`: a load time of NaN is "never"
/// ([`afsmc::model::NEVER`], as a typed table writes it), any other non-finite value an
/// error.
fn never_or_finite(cols: &[usize], mut v: Vec<f64>, i: usize) -> PyResult<Vec<f64>> {
    let never = ["step_time", "pick_time", "drop_time"];
    for (x, &j) in v.iter_mut().zip(cols) {
        if x.is_nan() && never.contains(&PARAMS[j].0) {
            *x = afsmc::model::NEVER;
        } else if !x.is_finite() {
            return Err(study_error(format!(
                "params: row {i}: {}: {x} is not finite",
                PARAMS[j].0
            )));
        }
    }
    Ok(v)
}

/// The batched model at the caller's parameter rows: `values` is an (n × k) matrix whose
/// columns are the parameters `names` (every one the study varies among them); the others
/// keep the study's values. A load time (`step_time`, `pick_time`, `drop_time`) of NaN is
/// "never". Row `i` is sample `i` (its noise and tone phases). Returns samples.csv's typed
/// columns, one row per (controller, row, replicate).
#[pyfunction]
#[pyo3(signature = (study, names, values, backend="auto", precision="simd", progress=None))]
fn simulate<'py>(
    py: Python<'py>,
    study: &PyStudy,
    names: Vec<String>,
    values: PyReadonlyArray2<'py, f64>,
    backend: &str,
    precision: &str,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<(Bound<'py, PyList>, Option<String>)> {
    let mut study = study.inner.clone();
    // The rows are the caller's: no Saltelli design columns.
    study.sensitivity = None;
    let cols = afsmc::mc::simulate::param_columns(&study, &names)
        .map_err(|e| study_error(format!("params: {e}")))?;
    let m = values.as_array();
    if m.ncols() != cols.len() {
        return Err(study_error(format!(
            "params: {} columns of values for {} names",
            m.ncols(),
            cols.len()
        )));
    }
    if m.nrows() == 0 {
        return Err(study_error("params: no rows"));
    }
    let mut rows = Vec::with_capacity(m.nrows());
    for (i, r) in m.outer_iter().enumerate() {
        let v = never_or_finite(&cols, r.to_vec(), i)?;
        rows.push(afsmc::mc::simulate::full_row(&study, &cols, &v));
    }
    study.samples = rows.len();
    let (be_name, precision) = (backend.to_string(), precision.to_string());
    let (cols, notice) = detached(py, progress, move |report| {
        let (be, notice) = self::backend(&be_name, &precision)?;
        let run =
            afsmc::mc::simulate::simulate(&study, rows, be.as_ref(), report).map_err(sim_error)?;
        Ok((
            afsmc::results::table::sample_columns(&study, &run, 0).map_err(|e| e.to_string())?,
            notice,
        ))
    })?;
    Ok((columns_to_py(py, cols)?, notice))
}

/// A run's metrics by name (samples.csv's names).
type MetricValues = Vec<(&'static str, f64)>;

/// Replicate `replicate` of sample `sample` of the study's design, under controller
/// `controller` (its index), alone with every `every`-th step traced, on the CPU in
/// `precision` (`simd` replays a SIMD batch bit for bit). With `params` (parameter names
/// and values, every varying one among them), that plant as sample `sample`. Returns the
/// trace's columns and the run's metrics (samples.csv's names; NaN where it diverged).
#[pyfunction]
#[pyo3(signature = (study, sample, controller=0, replicate=0, every=1, precision="simd", params=None))]
#[allow(clippy::too_many_arguments)]
fn trace<'py>(
    py: Python<'py>,
    study: &PyStudy,
    sample: usize,
    controller: usize,
    replicate: usize,
    every: u64,
    precision: &str,
    params: Option<(Vec<String>, Vec<f64>)>,
) -> PyResult<(Bound<'py, PyList>, MetricValues)> {
    let p = precision_of(precision).map_err(study_error)?;
    let study = &study.inner;
    let row = match params {
        None => None,
        Some((names, values)) => {
            let cols = afsmc::mc::simulate::param_columns(study, &names)
                .map_err(|e| study_error(format!("params: {e}")))?;
            if values.len() != cols.len() {
                return Err(study_error(format!(
                    "params: {} values for {} names",
                    values.len(),
                    cols.len()
                )));
            }
            let values = never_or_finite(&cols, values, 0)?;
            Some(afsmc::mc::simulate::full_row(study, &cols, &values))
        }
    };
    let t = detached(py, None, |_| {
        afsmc::run::replay::trace_sample(study, sample, row, replicate, controller, p, every)
    })?;
    let metrics = afsmc::sim::metrics::METRIC_NAMES
        .iter()
        .map(|&m| {
            let v = if t.metrics.diverged {
                f64::NAN
            } else {
                t.metrics.get(m).unwrap_or(f64::NAN)
            };
            (m, v)
        })
        .collect();
    let cols = afsmc::results::table::trace_columns(&t.trace);
    Ok((columns_to_py(py, cols)?, metrics))
}

#[pymodule]
fn _afsmc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("StudyError", m.py().get_type::<StudyError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<PyStudy>()?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(trace, m)?)?;
    Ok(())
}
