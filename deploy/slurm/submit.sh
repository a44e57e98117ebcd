#!/usr/bin/env bash
# Run an afsmc study on a Slurm cluster: a job array of N shards, then a merge job that
# depends on it.
#   deploy/slurm/submit.sh STUDY RUN N [sbatch options for both jobs…]
# writes RUN/shards/K (one shard folder per task), RUN/report (the merged report) and
# RUN/logs/. Prints "ARRAY_JOB_ID MERGE_JOB_ID". With AFSMC_WAIT=1 it waits for the merge
# job to end and exits non-zero if it did not succeed (used by the tests).
# Environment passed to the jobs: AFSMC (the binary: default `afsmc` on PATH, else this
# checkout's target/release/afsmc; checked before anything is submitted), AFSMC_ARGS (more
# `afsmc run` options).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
AFSMC=${AFSMC:-$(command -v afsmc || echo "$here/../../target/release/afsmc")}
if ! [ -x "$AFSMC" ] && ! AFSMC=$(command -v "$AFSMC"); then
  echo "submit.sh: no afsmc binary at '${AFSMC}': build it (cargo build --release) or set AFSMC=/path/to/afsmc; nothing was submitted" >&2
  exit 2
fi
AFSMC=$(realpath "$AFSMC")
export AFSMC
STUDY=$(realpath "${1:?usage: submit.sh STUDY RUN N [sbatch options]}")
mkdir -p "${2:?usage: submit.sh STUDY RUN N}"
RUN=$(realpath "$2")
N=${3:?usage: submit.sh STUDY RUN N}
shift 3
mkdir -p "$RUN/logs" "$RUN/shards"
array=$(sbatch --parsable --array="0-$((N - 1))" --export="ALL,AFSMC_SHARDS=$N" \
  --output="$RUN/logs/shard-%a.out" "$@" "$here/shard.sbatch" "$STUDY" "$RUN")
array=${array%%;*}
wait=()
[ "${AFSMC_WAIT:-0}" = 1 ] && wait=(--wait)
set +e
merge=$(sbatch --parsable "${wait[@]}" --dependency="afterok:$array" --kill-on-invalid-dep=yes \
  --output="$RUN/logs/merge.out" "$@" "$here/merge.sbatch" "$RUN")
rc=$?
set -e
merge=${merge%%;*}
echo "$array $merge"
if [ "${AFSMC_WAIT:-0}" = 1 ]; then
  # sbatch --wait exits 0 even for a merge cancelled by --kill-on-invalid-dep: ask Slurm.
  state=$(scontrol show job "$merge" | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p' | head -n 1)
  if [ "$rc" -ne 0 ] || [ "$state" != COMPLETED ]; then
    echo "submit.sh: merge job $merge ended $state (a shard failed? see $RUN/logs/)" >&2
    exit 1
  fi
fi
