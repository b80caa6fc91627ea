# omg batch on Kubernetes: one pod per shard of pipelines/farm.toml, as an Indexed Job.
# `--shard auto` reads the pod's JOB_COMPLETION_INDEX (from 0) and OMG_SHARD_COUNT, which must
# equal `completions`. Every pod writes only its own files, journal and shard manifest into the
# shared volume; a pod that is killed is rerun (backoffLimitPerIndex) and resumes from its
# journal. Apply merge-job.yaml once this Job has completed:
#   kubectl apply -f shards-job.yaml
#   kubectl wait --for=condition=complete job/omg-farm --timeout=24h
#   kubectl apply -f merge-job.yaml
# Validated by tests/python/test_farm.py (kubernetes-validate --strict); not run in CI (no cluster).
apiVersion: batch/v1
kind: Job
metadata:
  name: omg-farm
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: omg
          image: registry.example.com/omg:0.1.0
          command: [omg, batch, /work/farm.toml, --out, /work/out, --text-model, /work/text-model,
                    --shard, auto, --jobs, "2", --progress, none]
          env:
            - name: OMG_SHARD_COUNT
              value: "4"
          resources:
            # A shard of pipelines/farm.toml peaked at 273 MiB resident (measured).
            requests: {cpu: "2", memory: 1Gi}
            limits: {memory: 1Gi}
          volumeMounts:
            - name: work
              mountPath: /work
      volumes:
        - name: work
          persistentVolumeClaim:
            claimName: omg-work
