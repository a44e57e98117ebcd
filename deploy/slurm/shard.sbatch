#!/usr/bin/env bash
# One shard of an afsmc study, as one task of a Slurm job array: task id K runs shard K of
# $AFSMC_SHARDS into RUN/shards/K. Submitted by submit.sh; rerun one failed shard (and then
# the merge) as the README's "On a cluster" section types it.
# Environment: AFSMC_SHARDS (the shard count, required), AFSMC (the binary; default `afsmc`
# on PATH), AFSMC_ARGS (more `afsmc run` options, e.g. "--backend gpu").
#SBATCH --job-name=afsmc-shard
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
set -euo pipefail
STUDY=${1:?usage: shard.sbatch STUDY RUN}
RUN=${2:?usage: shard.sbatch STUDY RUN}
: "${AFSMC_SHARDS:?set AFSMC_SHARDS to the shard count (submit.sh does)}"
mkdir -p "$RUN/shards"
# --shards N makes the array task id the shard number, so a rerun of one task (whose
# SLURM_ARRAY_TASK_COUNT is 1) is still shard K of N. --resume continues a task that was
# killed or timed out from its checkpoints (on a first run it changes nothing).
# shellcheck disable=SC2086
exec "${AFSMC:-afsmc}" run "$STUDY" --shard auto --shards "$AFSMC_SHARDS" \
  --out "$RUN/shards/$SLURM_ARRAY_TASK_ID" --resume --quiet ${AFSMC_ARGS:-}
