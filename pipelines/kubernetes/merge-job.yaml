# The merge of shards-job.yaml's shard manifests into /work/out/manifest.json (apply it once that
# Job has completed). Validated by tests/python/test_farm.py (kubernetes-validate --strict).
apiVersion: batch/v1
kind: Job
metadata:
  name: omg-farm-merge
spec:
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: omg
          image: registry.example.com/omg:0.1.0
          command: [omg, manifest, merge,
                    /work/out/manifest.shard-1-of-4.json, /work/out/manifest.shard-2-of-4.json,
                    /work/out/manifest.shard-3-of-4.json, /work/out/manifest.shard-4-of-4.json,
                    -o, /work/out/manifest.json]
          resources:
            requests: {cpu: "1", memory: 512Mi}
          volumeMounts:
            - name: work
              mountPath: /work
      volumes:
        - name: work
          persistentVolumeClaim:
            claimName: omg-work
