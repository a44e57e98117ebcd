#!/usr/bin/env bash
# Merge the shards of RUN/shards into RUN/report (report.md, report.html, summary.json,
# samples.csv, figures: what `afsmc run` writes). Submitted by submit.sh after the array with
# --dependency=afterok:ARRAY --kill-on-invalid-dep=yes, so it runs only when every shard
# succeeded and is cancelled (not left pending forever) when one failed.
#SBATCH --job-name=afsmc-merge
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
set -euo pipefail
RUN=${1:?usage: merge.sbatch RUN}
exec "${AFSMC:-afsmc}" merge "$RUN/shards" --out "$RUN/report"
