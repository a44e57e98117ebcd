"""Sobol indices of the tracking error with SALib, the model run by afsmc.

SALib draws a Saltelli design over the parameters the study varies, `afsmc.simulate` runs
every plant of it in one call (on SIMD lanes or a GPU), SALib analyses the result; afsmc's
own estimate on its own design is printed beside it. Then the worst plant of the design is
traced.

    pip install ./python SALib
    python examples/salib_sobol.py [STUDY] [--base N] [--horizon SECONDS]

The default study is studies/sensitivity.toml at N = 256 base rows over 1 s (a minute or
two on two cores); the study's own horizon and N are its full size.
"""

import argparse
import pathlib
import re

import numpy as np
from SALib.analyze import sobol as analyze
from SALib.sample import sobol as sample

import afsmc

ROOT = pathlib.Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", nargs="?", default=str(ROOT / "studies" / "sensitivity.toml"))
    ap.add_argument("--base", type=int, default=256, help="N, Saltelli base rows (a power of 2)")
    ap.add_argument("--horizon", type=float, default=1.0, help="simulated seconds")
    ap.add_argument("--metric", default="task.pos.max")
    ap.add_argument("--backend", default="auto")
    a = ap.parse_args()

    text = pathlib.Path(a.study).read_text()
    text = re.sub(r"^horizon = .*$", f"horizon = {a.horizon}", text, count=1, flags=re.M)
    text = re.sub(r"^base = .*$", f"base = {a.base}", text, count=1, flags=re.M)
    study = afsmc.Study.from_toml(text)

    # SALib's design over the study's own distributions, run as a function.
    problem = afsmc.problem(study)
    x = sample.sample(problem, a.base, calc_second_order=False, seed=1)
    m = afsmc.simulate(study, x, backend=a.backend)
    m = m[m["controller"] == study.controllers[0]]
    y = m[a.metric].to_numpy()
    if np.isnan(y).any():
        print(f"{int(np.isnan(y).sum())} plants diverged; their rows are NaN and SALib cannot use them")
        return
    si = analyze.analyze(problem, y, calc_second_order=False, seed=1)

    # afsmc's own estimate: the study's [sensitivity] design, run whole.
    ours = afsmc.run(study, backend=a.backend, step_check=0).summary["summary"]["sobol"]
    (mine,) = [r for r in ours["controllers"][0]["metrics"] if r["metric"] == a.metric]
    idx = mine["indices"]["indices"]

    print(f"\nSobol indices of {a.metric}, N = {a.base}, {a.horizon} s")
    print(f"{'parameter':>12}  {'SALib S1':>9} {'ST':>7}   {'afsmc S1':>9} {'ST':>7}  afsmc ST 95 %")
    for i, name in enumerate(problem["names"]):
        ci = idx[i]["total_ci"]
        print(f"{name:>12}  {si['S1'][i]:9.3f} {si['ST'][i]:7.3f}   {idx[i]['first']:9.3f} "
              f"{idx[i]['total']:7.3f}  [{ci['lo']:.3f}, {ci['hi']:.3f}]")

    # The worst plant of SALib's design, traced alone (on the CPU, in the batch's arithmetic:
    # its metrics are the row's).
    worst = m.iloc[int(np.argmax(y))]
    tr = afsmc.trace(study, worst, every=max(1, int(round(a.horizon / 1e-4)) // 500))
    print(f"\nworst plant of the design: {a.metric} = {worst[a.metric]:.3g}, traced: "
          f"{tr.attrs['metrics'][a.metric]:.3g}")
    print("  " + ", ".join(f"{k} = {worst[k]:.3g}" for k in problem["names"]))
    e = np.hypot(tr["x"] - tr["x_ref"], tr["y"] - tr["y_ref"])
    print(f"  tip error over time: largest {e.max():.3g} m at t = {tr['t'][int(np.argmax(e))]:.3f} s")


if __name__ == "__main__":
    main()
