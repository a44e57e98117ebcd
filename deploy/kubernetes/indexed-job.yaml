# An afsmc study as a Kubernetes Indexed Job: pod i runs shard i of `completions` (the pod
# sees its index as JOB_COMPLETION_INDEX; `--shards` must equal `completions`). Every pod
# writes into a shared volume; merge afterwards, e.g. with a one-pod Job running
#   afsmc merge /data/run/shards --out /data/run/report
# Not run by the tests (no cluster here); the index path of `--shard auto` is tested through
# the environment variable (tests/shards.rs, shard_auto_reads_the_scheduler_variables).
apiVersion: batch/v1
kind: Job
metadata:
  name: afsmc-paper-mc
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  backoffLimitPerIndex: 2      # retries a failed shard on its own (Kubernetes ≥ 1.29)
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: afsmc:latest  # an image with the afsmc binary and the study file
          command: ["sh", "-c"]
          args:
            - afsmc run /data/study.toml --shard auto --shards 16 --quiet
              --out /data/run/shards/$JOB_COMPLETION_INDEX
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: afsmc-data }
