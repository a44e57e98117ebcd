"""afsmc against a real peer, SALib: the same Saltelli design's Sobol indices from afsmc's
estimator (summary.json) and from SALib's, and SALib's own design run through `afsmc
simulate`. Run by tests/python.rs (`cargo test`) with AFSMC naming the binary."""

import os
import pathlib
import re
import subprocess
import tomllib

import numpy as np
import pandas as pd
import pytest
from SALib.analyze import sobol as salib_sobol
from SALib.sample import sobol as salib_sample

ROOT = pathlib.Path(__file__).resolve().parents[2]
AFSMC = os.environ.get("AFSMC", str(ROOT / "target" / "release" / "afsmc"))
METRICS = ["task.pos.max", "task.pos.rms", "tau.rms"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """studies/sensitivity.toml at N = 64 base rows over 0.2 s, run by afsmc."""
    d = tmp_path_factory.mktemp("salib")
    text = (ROOT / "studies" / "sensitivity.toml").read_text()
    text = re.sub(r"^horizon = 10\.0", "horizon = 0.2", text, flags=re.M)
    text = re.sub(r"^base = 1024", "base = 64", text, flags=re.M)
    study = d / "small.toml"
    study.write_text(text)
    out = d / "out"
    subprocess.run(
        [AFSMC, "run", str(study), "--backend", "cpu", "--quiet", "--out", str(out)],
        check=True,
    )
    summary = pd.read_json(out / "summary.json", typ="series")["summary"]
    resolved = tomllib.loads((out / "study.resolved.toml").read_text())
    return {
        "dir": d,
        "study": study,
        "samples": pd.read_csv(out / "samples.csv"),
        "sobol": summary["sobol"],
        "plant": resolved["plant"],
    }


def design(samples, names, metric):
    """f_A, f_B (N) and f_AB (N × d) of the design's rows, by base row."""
    df = samples[samples["controller"] == "afsmc"]

    def col(matrix):
        rows = df[df["matrix"] == matrix].sort_values("base")
        return rows[metric].to_numpy(dtype=np.float64)

    ab = np.column_stack([col(f"AB_{i + 1}") for i in range(len(names))])
    return col("A"), col("B"), ab


def afsmc_indices(sobol, metric):
    c = sobol["controllers"][0]
    (m,) = [m for m in c["metrics"] if m["metric"] == metric]
    return m["indices"]["indices"]


def test_the_same_estimator_gives_the_same_indices_to_1e_9(run):
    names = run["sobol"]["parameters"]
    for metric in METRICS:
        a, b, ab = design(run["samples"], names, metric)
        assert len(a) == 64 and ab.shape == (64, len(names))
        # afsmc centres the outputs by the mean of f_A ∪ f_B; so does this call.
        m = np.concatenate([a, b]).mean()
        ours = afsmc_indices(run["sobol"], metric)
        for i, name in enumerate(names):
            s1 = salib_sobol.first_order(a - m, ab[:, i] - m, b - m)
            st = salib_sobol.total_order(a - m, ab[:, i] - m, b - m)
            assert abs(s1 - ours[i]["first"]) <= 1e-9, (metric, name, s1, ours[i])
            assert abs(st - ours[i]["total"]) <= 1e-9, (metric, name, st, ours[i])


def test_salib_analyze_falls_in_afsmcs_intervals(run):
    names = run["sobol"]["parameters"]
    problem = {"num_vars": len(names), "names": names}
    for metric in METRICS:
        a, b, ab = design(run["samples"], names, metric)
        # SALib's layout without second order: per base row A, AB_1 … AB_d, B.
        y = np.column_stack([a, ab, b]).ravel()
        si = salib_sobol.analyze(problem, y, calc_second_order=False, seed=1)
        ours = afsmc_indices(run["sobol"], metric)
        for i, name in enumerate(names):
            lo, hi = ours[i]["first_ci"]["lo"], ours[i]["first_ci"]["hi"]
            assert lo <= si["S1"][i] <= hi, (metric, name, si["S1"][i], lo, hi)
            lo, hi = ours[i]["total_ci"]["lo"], ours[i]["total_ci"]["hi"]
            assert lo <= si["ST"][i] <= hi, (metric, name, si["ST"][i], lo, hi)


def test_salibs_design_through_afsmc_simulate(run):
    """SALib draws the design, afsmc runs it as a function of the parameters, SALib analyses
    it; the input that drives the error most is the one afsmc's own design finds."""
    names = run["sobol"]["parameters"]
    bounds = [run["plant"][n]["uniform"] for n in names]
    problem = {"num_vars": len(names), "names": names, "bounds": bounds}
    x = salib_sample.sample(problem, 64, calc_second_order=False, seed=7)
    params = run["dir"] / "params.csv"
    pd.DataFrame(x, columns=names).to_csv(params, index=False, float_format="%.17g")
    out = run["dir"] / "metrics.csv"
    subprocess.run(
        [AFSMC, "simulate", str(run["study"]), "--backend", "cpu",
         "--params", str(params), "--out", str(out)],
        check=True,
    )
    got = pd.read_csv(out)
    assert len(got) == len(x)
    # Row i is the plant of parameter row i.
    np.testing.assert_array_equal(got[names].to_numpy(), x)
    metric = "task.pos.max"
    si = salib_sobol.analyze(
        problem, got[metric].to_numpy(), calc_second_order=False, seed=1
    )
    ours = afsmc_indices(run["sobol"], metric)
    top = int(np.argmax([ix["total"] for ix in ours]))
    assert int(np.argmax(si["ST"])) == top, (names[top], dict(zip(names, si["ST"])))
