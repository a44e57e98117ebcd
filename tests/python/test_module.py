"""The Python module (python/, `pip install ./python`): its run, load, simulate and trace
against each other and against the command line, its errors, Ctrl-C, and SALib through
`afsmc.simulate`. Run by tests/python.rs (`cargo test`) with AFSMC naming the binary;
skipped when the module is not installed, unless AFSMC_REQUIRE_PYTHON=1 (CI)."""

import os
import pathlib
import re
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pandas as pd
import pytest

try:
    import afsmc
except ImportError:
    if os.environ.get("AFSMC_REQUIRE_PYTHON") == "1":
        raise
    pytest.skip("the afsmc module is not installed (pip install ./python)", allow_module_level=True)

from SALib.analyze import sobol as salib_sobol
from SALib.sample import sobol as salib_sample

ROOT = pathlib.Path(__file__).resolve().parents[2]
AFSMC = os.environ.get("AFSMC", str(ROOT / "target" / "release" / "afsmc"))


def small(name, **subs):
    """A study file of the repository with some `key = value` lines replaced."""
    text = (ROOT / "studies" / name).read_text()
    for key, value in subs.items():
        text, n = re.subn(rf"^{key} = .*$", f"{key} = {value}", text, count=1, flags=re.M)
        assert n == 1, (name, key)
    return text


@pytest.fixture(scope="module")
def digital(tmp_path_factory):
    """studies/digital.toml (two controllers, sampled, noise) at 0.05 s, 12 samples with 2
    noise replicates, run into a folder."""
    d = tmp_path_factory.mktemp("module")
    text = small("digital.toml", horizon="0.05", samples="12", noise_replicates="2")
    study = d / "digital.toml"
    study.write_text(text)
    out = d / "out"
    r = afsmc.run(str(study), backend="cpu", out=out, step_check=0, progress=False)
    return {"dir": d, "study": study, "run": r, "out": out}


def test_run_and_load_give_one_table(digital):
    r = digital["run"]
    assert r.report == digital["out"] / "report.html" and r.report.is_file()
    assert r.summary["schema"].startswith("afsmc.summary")
    assert r.columns["task.pos.max"]["unit"] == "m"
    st = afsmc.Study.from_file(str(digital["study"]))
    assert len(r.samples) == len(st.controllers) * 12 * 2
    assert r.samples["diverged"].dtype == bool
    again = afsmc.load(digital["out"])
    pd.testing.assert_frame_equal(r.samples, again.samples, check_exact=True)
    assert again.summary == r.summary
    # No folder given: the same table, the folder gone.
    mem = afsmc.run(str(digital["study"]), backend="cpu", step_check=0, progress=False)
    assert mem.folder is None and mem.report is None
    pd.testing.assert_frame_equal(r.samples, mem.samples, check_exact=True)


def test_simulate_of_the_studys_rows_is_the_run(digital):
    """The study's own sample matrix through simulate: the run's samples.csv, bit for bit
    (through the csv's shortest round-trip numbers)."""
    r = digital["run"]
    st = afsmc.Study.from_file(str(digital["study"]))
    first = r.samples[(r.samples["controller"] == st.controllers[0]) & (r.samples["replicate"] == 0)]
    params = first.sort_values("sample")[st.varying]
    np.testing.assert_array_equal(st.design(), params.to_numpy())
    for form in (params, {k: params[k].to_numpy() for k in params}, params.to_numpy()):
        got = afsmc.simulate(st, form, backend="cpu", progress=False)
        pd.testing.assert_frame_equal(got, r.samples, check_exact=True)


def test_simulate_matches_the_command_line(digital, tmp_path):
    st = afsmc.Study.from_file(str(digital["study"]))
    rng = np.random.default_rng(3)
    x = np.column_stack([rng.uniform(lo, hi, 5) for _, _, (lo, hi) in st.distributions()])
    table = tmp_path / "params.csv"
    pd.DataFrame(x, columns=st.varying).to_csv(table, index=False, float_format="%.17g")
    out = tmp_path / "cli.csv"
    subprocess.run([AFSMC, "simulate", str(digital["study"]), "--backend", "cpu", "--params",
                    str(table), "--out", str(out)], check=True, capture_output=True)
    cli = pd.read_csv(out)
    got = afsmc.simulate(st, x, backend="cpu", progress=False)
    assert list(got.columns) == list(cli.columns)
    cli["diverged"] = cli["diverged"].astype(bool)
    for c in ("step_time", "pick_time", "drop_time"):
        cli[c] = cli[c].where(cli[c] < 1e30)
    pd.testing.assert_frame_equal(got, cli, check_exact=True, check_dtype=False)


def test_trace_is_the_counted_run(digital):
    """A trace in the batch's arithmetic ends with the metrics the batch counted."""
    r = digital["run"]
    st = afsmc.Study.from_file(str(digital["study"]))
    name = st.controllers[1]
    row = r.samples[(r.samples["controller"] == name) & (r.samples["sample"] == 5)
                    & (r.samples["replicate"] == 1)].iloc[0]
    tr = afsmc.trace(st, 5, controller=name, replicate=1, every=10)
    for m in ("task.pos.max", "task.pos.rms", "tau.rms", "switching"):
        assert tr.attrs["metrics"][m] == row[m], m
    # Every 10th step from t = 0 to the horizon.
    dt10 = tr["t"].iloc[1] - tr["t"].iloc[0]
    np.testing.assert_allclose(np.diff(tr["t"]), dt10, rtol=1e-9)
    assert tr["t"].iloc[-1] == pytest.approx(0.05) and len(tr) == round(0.05 / dt10) + 1
    assert {"q1", "e2", "tau1", "mu", "theta_3_2", "x_ref"} <= set(tr.columns)
    # The tracking error is q − q_ref, as MODEL.md resolves the paper's sign.
    np.testing.assert_allclose(tr["e1"], tr["q1"] - tr["q_ref1"], atol=1e-12)
    f64 = afsmc.trace(st, 5, controller=1, replicate=1, every=10, precision="f64")
    assert f64.attrs["metrics"]["task.pos.max"] == pytest.approx(row["task.pos.max"], rel=1e-3)
    # `afsmc trace` writes the same table.
    out = digital["dir"] / "trace.csv"
    subprocess.run([AFSMC, "trace", str(digital["study"]), "--sample", "5", "--replicate", "1",
                    "--controller", name, "--every", "10", "--out", str(out)],
                   check=True, capture_output=True)
    pd.testing.assert_frame_equal(pd.read_csv(out), tr, check_exact=True)
    # A row of the table is traced as itself: its parameters, sample, replicate, controller.
    same = afsmc.trace(st, row, every=10)
    pd.testing.assert_frame_equal(same, tr, check_exact=True)
    # A row of simulate's result: its plant, as simulate ran it.
    x = {k: [v * 1.05] for k, v in row[st.varying].items()}
    got = afsmc.simulate(st, x, backend="cpu", progress=False).iloc[-1]
    assert afsmc.trace(st, got).attrs["metrics"]["task.pos.rms"] == got["task.pos.rms"]


def test_errors_are_study_errors_with_the_cli_message(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(small("paper-mc.toml", m1="-1.0"))
    cli = subprocess.run([AFSMC, "run", str(bad), "--out", str(tmp_path / "o")],
                         capture_output=True, text=True)
    assert cli.returncode != 0
    with pytest.raises(afsmc.StudyError) as e:
        afsmc.run(str(bad), progress=False)
    assert str(e.value) in cli.stderr, (str(e.value), cli.stderr)
    assert "m1" in str(e.value)
    st = afsmc.Study.from_toml((ROOT / "studies" / "paper-mc.toml").read_text())
    cases = [
        (lambda: afsmc.simulate(st, {"mass": [1.0]}), "`mass` is not a parameter"),
        (lambda: afsmc.simulate(st, {"m1": [0.8]}), "which the table does not give"),
        (lambda: afsmc.simulate(st, np.ones((2, 3))), "the study varies 10 parameters"),
        (lambda: afsmc.simulate(st, np.full((1, 10), np.nan)), "is not finite"),
        (lambda: afsmc.simulate(st, np.ones((1, 10)), backend="tpu"), "backend: `tpu`"),
        (lambda: afsmc.trace(st, 10**6), "is not a sample of this study"),
        (lambda: afsmc.trace(st, 0, controller="pid"), "`pid` is not one of"),
        (lambda: afsmc.run(st, samples=0), "samples: must be ≥ 1"),
        (lambda: afsmc.run(tmp_path / "none.toml"), "no such study file"),
    ]
    for call, message in cases:
        with pytest.raises(afsmc.StudyError, match=re.escape(message)):
            call()
    # A negative mass in a row is refused as the study file would be.
    x = np.array([[lo for _, _, (lo, _) in st.distributions()]])
    x[0, 0] = -1.0
    with pytest.raises(afsmc.StudyError, match="sample 0.m1"):
        afsmc.simulate(st, x, backend="cpu", progress=False)


def test_progress_reaches_the_end(capfd):
    st = afsmc.Study.from_toml(small("paper-mc.toml", horizon="0.02"))
    x = np.array([[lo for _, _, (lo, _) in st.distributions()]] * 64)
    afsmc.simulate(st, x, backend="cpu", progress=True)
    err = capfd.readouterr().err
    assert "100 %" in err or "100%" in err, err


def test_ctrl_c_stops_the_batch_and_the_module_runs_again():
    """SIGINT during a long simulate raises KeyboardInterrupt within a second; the next
    call runs normally."""
    # Python leaves SIGINT ignored when its parent ignored it (a background job of a
    # script, as CI may run this); the interpreter's own handler is what is under test.
    script = textwrap.dedent(f"""
        import signal, sys, time, numpy as np, afsmc
        signal.signal(signal.SIGINT, signal.default_int_handler)
        st = afsmc.Study.from_file({str(ROOT / "studies" / "paper-mc.toml")!r})
        x = np.array([[lo for _, _, (lo, _) in st.distributions()]] * 4096)
        print("start", flush=True)
        t = time.time()
        try:
            afsmc.simulate(st, x, backend="cpu", progress=False)
            print("finished", flush=True)
        except KeyboardInterrupt:
            print("interrupted", time.time() - t, flush=True)
        small = afsmc.simulate(st, x[:8], backend="cpu", progress=False)
        print("again", len(small), flush=True)
    """)
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "start"
    time.sleep(1.5)
    sent = time.time()
    p.send_signal(signal.SIGINT)
    line = p.stdout.readline().split()
    stopped = time.time() - sent
    rest = p.communicate(timeout=120)[0]
    assert line[0] == "interrupted", (line, rest)
    assert stopped < 3.0, stopped
    assert "again 8" in rest, rest


def test_salib_design_through_simulate():
    """SALib draws the design from afsmc.problem, afsmc.simulate runs it, SALib analyses
    it: the indices agree with afsmc's own on its design (the same estimator to 1e-9, in
    test_salib.py; here the input that drives the error most), and SALib's total indices
    fall inside afsmc's 95 % intervals."""
    text = small("sensitivity.toml", horizon="0.2", base="64")
    st = afsmc.Study.from_toml(text)
    ours = afsmc.run(st, backend="cpu", step_check=0, progress=False).summary["summary"]["sobol"]
    problem = afsmc.problem(st)
    assert problem["names"] == ours["parameters"] and set(problem["dists"]) == {"unif"}
    x = salib_sample.sample(problem, 64, calc_second_order=False, seed=7)
    got = afsmc.simulate(st, x, backend="cpu", progress=False)
    got = got[got["controller"] == st.controllers[0]]
    np.testing.assert_array_equal(got[problem["names"]].to_numpy(), x)
    metric = "task.pos.max"
    si = salib_sobol.analyze(problem, got[metric].to_numpy(), calc_second_order=False, seed=1)
    (m,) = [m for m in ours["controllers"][0]["metrics"] if m["metric"] == metric]
    idx = m["indices"]["indices"]
    assert int(np.argmax(si["ST"])) == int(np.argmax([i["total"] for i in idx]))
    top = int(np.argmax(si["ST"]))
    assert idx[top]["total_ci"]["lo"] <= si["ST"][top] <= idx[top]["total_ci"]["hi"]


def test_to_polars(digital):
    pytest.importorskip("polars")
    r = digital["run"]
    pl = r.to_polars()
    assert pl.shape == r.samples.shape and pl.columns == list(r.samples.columns)
    assert str(pl["diverged"].dtype) == "Boolean" and str(pl["sample"].dtype) == "Int64"
    # NaN ("never", a diverged plant's metric) is null there.
    for c in ("step_time", "task.pos.max"):
        assert pl[c].null_count() == int(r.samples[c].isna().sum())
    np.testing.assert_array_equal(pl["task.pos.rms"].to_numpy(), r.samples["task.pos.rms"].to_numpy())


def test_parquet_is_the_csv_typed(digital, tmp_path):
    """--format both: pyarrow reads samples.parquet with typed columns, nulls for the
    missing values, the study, seed, version and provenance in its metadata, units on its
    fields; pandas and polars read it as the same table as samples.csv."""
    pa = pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq
    import json
    out = tmp_path / "both"
    st = afsmc.Study.from_file(str(digital["study"]))
    afsmc.run(st, backend="cpu", out=out, step_check=0, format="both", progress=False)
    t = pq.read_table(out / "samples.parquet")
    types = {f.name: f.type for f in t.schema}
    assert types["controller"] == pa.string() and types["sample"] == pa.int64()
    assert types["diverged"] == pa.bool_() and types["task.pos.max"] == pa.float64()
    assert not t.schema.field("sample").nullable and t.schema.field("diverged_at").nullable
    assert t.schema.field("task.pos.max").metadata[b"unit"] == b"m"
    meta = t.schema.metadata
    # The file's own key-value list has them too (for a reader without Arrow).
    kv = pq.read_metadata(out / "samples.parquet").metadata
    for k in (b"afsmc.study_toml", b"afsmc.seed", b"afsmc.version", b"afsmc.provenance"):
        assert kv[k] == meta[k], k
    assert meta[b"afsmc.study_toml"].decode() == (out / "study.resolved.toml").read_text()
    assert meta[b"afsmc.seed"].decode() == str(st.seed)
    assert meta[b"afsmc.version"].decode() == afsmc.__version__
    assert json.loads(meta[b"afsmc.provenance"])["backend"].startswith("cpu-")
    # "never" and "did not diverge" are nulls, not numbers.
    n = t.num_rows
    assert t.column("step_time").null_count == n and t.column("diverged_at").null_count == n
    # The same table as samples.csv (the digital fixture's run: same study, seed, backend).
    from_parquet = afsmc.load(out).samples
    pd.testing.assert_frame_equal(from_parquet, digital["run"].samples, check_exact=True,
                                  check_dtype=False)
    assert from_parquet["diverged"].dtype == bool and from_parquet["sample"].dtype == np.int64
    pl = pytest.importorskip("polars")
    frame = pl.read_parquet(out / "samples.parquet")
    assert frame.shape == from_parquet.shape and frame["step_time"].null_count() == n
    # Only parquet: the folder loads from it.
    only = tmp_path / "parquet"
    afsmc.run(st, backend="cpu", out=only, step_check=0, format="parquet", progress=False)
    assert not (only / "samples.csv").exists()
    pd.testing.assert_frame_equal(afsmc.load(only).samples, from_parquet, check_exact=True)
    with pytest.raises(afsmc.StudyError, match="format: `xml`"):
        afsmc.run(st, out=tmp_path / "x", format="xml", progress=False)
