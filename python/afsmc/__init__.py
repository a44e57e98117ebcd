"""afsmc from Python: robustness studies of the AFSMC controller on batches of perturbed
two-link arms, with their results as pandas DataFrames.

- ``afsmc.run(study, ...) -> Run``: a whole study, as ``afsmc run`` runs it (the step-size
  check, the worst-case replays, the report when ``out`` is given).
- ``afsmc.load(folder) -> Run``: a folder that ``afsmc run`` or ``afsmc merge`` wrote.
- ``afsmc.simulate(study, params) -> DataFrame``: the batched model as a function, one row
  of metrics per plant (and controller) of a parameter matrix: what a SALib, OpenTURNS or
  Optuna script calls.
- ``afsmc.trace(study, sample) -> DataFrame``: one plant's time series.
- ``afsmc.problem(study) -> dict``: the study's varying parameters as a SALib problem.

A study is a path to a study file, its TOML text, or an ``afsmc.Study``
(``Study.from_file``, ``Study.from_toml``). Errors in it, or in
an argument, raise ``afsmc.StudyError`` with the command line's one-line message. Long calls
show a progress bar on a terminal (``progress=False`` silences it; ``True`` forces it) and
stop at Ctrl-C with ``KeyboardInterrupt``.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Any, Dict, Optional, Sequence, Union

import numpy as np
import pandas as pd

from ._afsmc import Study, StudyError, __version__
from . import _afsmc

__all__ = [
    "Run",
    "Study",
    "StudyError",
    "load",
    "problem",
    "run",
    "simulate",
    "trace",
    "__version__",
]

StudyLike = Union[str, "os.PathLike[str]", Study]

# Load times whose value "never" samples.csv stores as this number; a DataFrame has NaN.
_NEVER = 1.0e30
_NEVER_COLUMNS = ("step_time", "pick_time", "drop_time")


def _as_study(s: StudyLike) -> Study:
    """A study from a path to its file, its TOML text, or a ``Study`` (returned as is).

    The warnings the command line prints when it loads a study are issued as Python
    warnings."""
    if isinstance(s, Study):
        return s
    if isinstance(s, os.PathLike) or (isinstance(s, str) and "\n" not in s and "=" not in s):
        p = Path(s)
        if not p.is_file():
            raise StudyError(f"{p}: no such study file")
        st = Study.from_file(str(p))
    elif isinstance(s, str):
        st = Study.from_toml(s)
    else:
        raise TypeError(f"a study is a path, TOML text or afsmc.Study, not {type(s).__name__}")
    for w in st.warnings:
        warnings.warn(f"afsmc: {w}", stacklevel=3)
    return st


class _Bar:
    """Progress in plant-steps: tqdm's bar when tqdm is installed, else one line on stderr."""

    def __init__(self, label: str, show: Optional[bool]):
        self.show = sys.stderr.isatty() if show is None else bool(show)
        self.label = label
        self.bar = None
        self.last = -1

    def __call__(self, done: int, total: int) -> None:
        if not self.show or total == 0:
            return
        try:
            from tqdm.auto import tqdm
        except ImportError:
            tqdm = None
        if tqdm is not None:
            if self.bar is None:
                self.bar = tqdm(total=total, desc=self.label, unit=" plant-steps", unit_scale=True)
            self.bar.update(done - self.bar.n)
            return
        pct = int(100 * done / total)
        if pct != self.last:
            self.last = pct
            sys.stderr.write(f"\r{self.label}: {pct:3d} % of {total:.3g} plant-steps")
            sys.stderr.flush()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.show and self.last >= 0:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _with_bar(label: str, progress: Optional[bool], call):
    bar = _Bar(label, progress)
    try:
        return call(bar if bar.show else None)
    finally:
        bar.close()


def _notice(n: Optional[str]) -> None:
    if n:
        print(f"afsmc: {n}", file=sys.stderr)


def _frame(pairs) -> pd.DataFrame:
    """A DataFrame of ``(name, array)`` pairs, the arrays not copied where pandas allows."""
    return pd.DataFrame(dict(pairs), copy=False)


class Run:
    """The results of a study: ``samples`` (one row per controller, sample and replicate:
    the parameters, ``diverged`` and every metric, in SI units; NaN where a plant diverged or
    a load never switches on), ``summary`` (summary.json as a dict), ``columns`` (each
    column's unit and meaning), ``report`` (report.html, or None when nothing was kept)."""

    def __init__(self, samples: pd.DataFrame, summary: Dict[str, Any], columns: Dict[str, Dict[str, Any]],
                 folder: Optional[Path], console: Optional[str] = None):
        self.samples = samples
        self.summary = summary
        self.columns = columns
        self.folder = folder
        self.console = console

    @property
    def report(self) -> Optional[Path]:
        if self.folder is None:
            return None
        p = self.folder / "report.html"
        return p if p.is_file() else None

    def to_polars(self):
        """``samples`` as a polars DataFrame (needs polars; not pyarrow): the numpy columns
        handed over, a missing value (NaN here) as polars' null."""
        try:
            import polars as pl
        except ImportError as e:
            raise ImportError("Run.to_polars needs polars: pip install polars") from e
        return pl.DataFrame({c: self.samples[c].to_numpy() for c in self.samples.columns},
                            nan_to_null=True)

    def __repr__(self) -> str:
        where = f", folder {str(self.folder)!r}" if self.folder else ""
        s = self.summary.get("summary", {})
        return (f"<afsmc.Run {s.get('study', '?')!r}: {len(self.samples)} rows, "
                f"{self.samples.shape[1]} columns{where}>")


def _columns_dict(doc: Dict[str, Any]) -> Dict[str, Dict[str, Any]]:
    return {c["name"]: {k: v for k, v in c.items() if k != "name"} for c in doc["columns"]}


def _has_pyarrow() -> bool:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    return True


def load(folder: Union[str, "os.PathLike[str]"]) -> Run:
    """The results in a folder that ``afsmc run`` or ``afsmc merge`` wrote. The samples have
    the same types as ``simulate``'s (``diverged`` boolean, NaN for "never"), read from
    samples.parquet when there is one and pyarrow is installed, else from samples.csv."""
    folder = Path(folder)
    csv, parquet = folder / "samples.csv", folder / "samples.parquet"
    need = ["samples.columns.json", "summary.json"]
    missing = [n for n in need if not (folder / n).is_file()]
    if not csv.is_file() and not parquet.is_file():
        missing.insert(0, "samples.csv or samples.parquet")
    if missing:
        raise StudyError(f"{folder}: not a folder of afsmc run or merge (no {', '.join(missing)})")
    columns = _columns_dict(json.loads((folder / "samples.columns.json").read_text()))
    if parquet.is_file() and (_has_pyarrow() or not csv.is_file()):
        # Typed already: nulls are NaN here.
        samples = pd.read_parquet(parquet)
    else:
        samples = pd.read_csv(csv, dtype={"controller": str, "matrix": str})
        if "diverged" in samples:
            samples["diverged"] = samples["diverged"].astype(bool)
        for c in _NEVER_COLUMNS:
            if c in samples:
                samples[c] = samples[c].where(samples[c] < _NEVER)
    summary = json.loads((folder / "summary.json").read_text())
    return Run(samples, summary, columns, folder)


def run(study: StudyLike, samples: Optional[int] = None, seed: Optional[int] = None,
        backend: str = "auto", out: Optional[Union[str, "os.PathLike[str]"]] = None,
        precision: str = "simd", step_check: Optional[int] = None, resume: bool = False,
        format: str = "csv", progress: Optional[bool] = None) -> Run:
    """Run a study as ``afsmc run`` does, into ``out`` (kept: report.html, figures, csv)
    or into a temporary folder that is removed once its results are read.

    ``samples``, ``seed``: override the study's. ``backend``: ``auto`` (a GPU if there is
    one, else the CPU), ``cpu`` or ``gpu``; ``precision``: the CPU's ``simd``, ``f32`` or
    ``f64``. ``step_check``: samples of the step-size self-check (0 skips it).
    ``resume``: continue the checkpoints of a run into ``out`` that was interrupted
    (Ctrl-C keeps its finished chunks in ``OUT.partial``, as the command line does).
    ``format``: the table in ``out`` as ``csv`` (samples.csv), ``parquet`` (samples.parquet)
    or ``both``."""
    st = _as_study(study)
    kwargs = {} if step_check is None else {"step_check": int(step_check)}
    if resume:
        if out is None:
            raise StudyError("resume: only with out= (a temporary folder has nothing to resume)")
        kwargs["resume"] = True
    tmp = None
    if out is None:
        tmp = Path(tempfile.mkdtemp(prefix="afsmc-run-"))
        target = tmp / "run"
    else:
        target = Path(out)
    try:
        console, notice = _with_bar(
            st.name, progress,
            lambda bar: _afsmc.run(st, str(target), samples=samples, seed=seed, backend=backend,
                                   precision=precision, format=format, progress=bar, **kwargs))
        _notice(notice)
        r = load(target)
        r.console = console
        if tmp is not None:
            r.folder = None
        return r
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def _params_matrix(st: Study, params) -> "tuple[list[str], np.ndarray]":
    if isinstance(params, pd.DataFrame):
        names = [str(c) for c in params.columns]
        m = params.to_numpy(dtype=np.float64)
    elif isinstance(params, dict):
        names = [str(k) for k in params]
        cols = [np.asarray(params[k], dtype=np.float64).reshape(-1) for k in params]
        if len({len(c) for c in cols}) > 1:
            raise StudyError("params: the arrays differ in length")
        m = np.column_stack(cols) if cols else np.empty((0, 0))
    else:
        m = np.asarray(params, dtype=np.float64)
        if m.ndim == 1:
            m = m.reshape(1, -1)
        if m.ndim != 2:
            raise StudyError(f"params: a {m.ndim}-dimensional array; give one row per plant")
        names = list(st.varying)
        if m.shape[1] != len(names):
            raise StudyError(
                f"params: {m.shape[1]} columns; the study varies {len(names)} parameters "
                f"({', '.join(names)}), in that order")
    return names, np.ascontiguousarray(m, dtype=np.float64)


def simulate(study: StudyLike, params, backend: str = "auto", precision: str = "simd",
             progress: Optional[bool] = None) -> pd.DataFrame:
    """Every controller of the study on the plants of ``params``: one row of metrics per
    plant and controller (samples.csv's columns; row ``i`` is sample ``i``, its noise and
    load phases those of sample ``i`` of the study).

    ``params``: a DataFrame or a dict of arrays whose columns are parameter names (every
    one the study varies among them; the others keep the study's values), or a 2-D array
    whose columns are the study's varying parameters in order (``Study.varying``, SALib's
    sample matrix of ``problem(study)``)."""
    st = _as_study(study)
    names, m = _params_matrix(st, params)
    pairs, notice = _with_bar(
        st.name, progress,
        lambda bar: _afsmc.simulate(st, names, m, backend=backend, precision=precision,
                                    progress=bar))
    _notice(notice)
    return _frame(pairs)


def trace(study: StudyLike, sample, controller: Union[int, str, None] = None,
          replicate: Optional[int] = None, every: int = 1, precision: str = "simd",
          params: Optional[Dict[str, float]] = None) -> pd.DataFrame:
    """The time series of one plant: ``t``, per joint ``q``, ``q_ref``, ``qd``, ``qd_ref``,
    ``e``, ``ed``, ``tau``, ``s``, ``k``, ``tau_r``, ``theta_<set>_<joint>``,
    ``xi_<set>_<joint>``, then ``mu`` and the tip ``x``, ``y``, ``x_ref``, ``y_ref`` (SI
    units), every ``every``-th step. The run's metrics are in ``DataFrame.attrs["metrics"]``.

    ``sample``: a sample id of the study's design, or a row of ``Run.samples`` or of
    ``simulate``'s result (a pandas Series: its parameters, sample id, replicate and
    controller, so the trace is that row's run). ``params``: the plant's parameters instead
    of the design's (a dict; every parameter the study varies), as sample ``sample``.
    ``controller``: name or index (default the row's, else the first); ``replicate``:
    the noise replicate (default the row's, else 0).

    Run on the CPU in ``precision``: ``simd`` (the default batch arithmetic: the trace is
    the run a CPU study counted, to the bit), ``f32`` or ``f64``."""
    st = _as_study(study)
    if isinstance(sample, pd.Series):
        row = sample
        if params is None:
            params = {k: float(row[k]) for k in st.parameters if k in row.index}
        if controller is None and "controller" in row.index:
            controller = str(row["controller"])
        if replicate is None and "replicate" in row.index:
            replicate = int(row["replicate"])
        sample = int(row["sample"]) if "sample" in row.index else 0
    if controller is None:
        controller = 0
    if isinstance(controller, str):
        names = [c.replace(",", ";") for c in st.controllers]
        if controller not in names:
            raise StudyError(f"controller: `{controller}` is not one of {', '.join(names)}")
        controller = names.index(controller)
    p = None
    if params is not None:
        p = ([str(k) for k in params], [float(v) for v in params.values()])
    pairs, metrics = _afsmc.trace(st, int(sample), controller=int(controller),
                                  replicate=int(replicate or 0), every=int(every),
                                  precision=precision, params=p)
    df = _frame(pairs)
    df.attrs["metrics"] = dict(metrics)
    return df


def problem(study: StudyLike) -> Dict[str, Any]:
    """The study's varying parameters as a SALib problem: names, bounds and distributions
    (``unif``: [lo, hi]; ``norm``: [mean, sd]; ``truncnorm``: [lo, hi, mean, sd];
    ``lognorm``: [mean, sd] of the logarithm)."""
    st = _as_study(study)
    d = st.distributions()
    return {
        "num_vars": len(d),
        "names": [n for n, _, _ in d],
        "bounds": [list(a) for _, _, a in d],
        "dists": [k for _, k, _ in d],
    }
