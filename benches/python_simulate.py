"""afsmc.simulate against afsmc bench on the same backend, in one run: 8192 plants × 5000
steps of paper-mc (the bench's batch: the study's own first 8192 rows), alternated, best of
R each. Prints both rates and their ratio (BENCHMARKS.md, "From Python").

    pip install ./python
    python benches/python_simulate.py [--plants 8192] [--steps 5000] [--repeat 3] [--backend cpu]
"""

import argparse
import json
import pathlib
import re
import shutil
import subprocess
import time

import afsmc

ROOT = pathlib.Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--plants", type=int, default=8192)
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--backend", default="cpu", help="cpu or gpu (bench: cpu-simd or gpu)")
    ap.add_argument("--afsmc", default=shutil.which("afsmc") or str(ROOT / "target" / "release" / "afsmc"))
    a = ap.parse_args()

    text = (ROOT / "studies" / "paper-mc.toml").read_text()
    dt = float(re.search(r"^dt = ([0-9.e-]+)", text, flags=re.M).group(1))
    text = re.sub(r"^horizon = .*$", f"horizon = {a.steps * dt!r}", text, count=1, flags=re.M)
    study = afsmc.Study.from_toml(text)
    x = study.design(a.plants)
    work = a.plants * a.steps
    bench_backend = "cpu-simd" if a.backend == "cpu" else a.backend

    sim, bench = [], []
    for _ in range(a.repeat):
        t = time.perf_counter()
        df = afsmc.simulate(study, x, backend=a.backend, progress=False)
        sim.append(work / (time.perf_counter() - t))
        assert len(df) == a.plants
        out = subprocess.run([a.afsmc, "bench", "--plants", str(a.plants), "--steps", str(a.steps),
                              "--backends", bench_backend, "--json"],
                             check=True, capture_output=True, text=True).stdout
        (rec,) = [r for r in json.loads(out) if r["plants"] == a.plants]
        bench.append(rec["plant_steps_per_s"])
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
    print(f"{cpu}; {a.plants} plants x {a.steps} steps, best of {a.repeat}")
    print(f"afsmc.simulate ({a.backend}): {max(sim):.3e} plant-steps/s  (all: {', '.join(f'{v:.3e}' for v in sim)})")
    print(f"afsmc bench ({bench_backend}): {max(bench):.3e} plant-steps/s  (all: {', '.join(f'{v:.3e}' for v in bench)})")
    print(f"ratio simulate / bench: {max(sim) / max(bench):.3f}")


if __name__ == "__main__":
    main()
