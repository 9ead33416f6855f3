# A sharded lfbuild on Kubernetes (docs/sharding.md): an Indexed Job of N
# shards (the shard index is the pod's JOB_COMPLETION_INDEX) and a merge Job.
# Kubernetes has no job-to-job dependency, so the merge is applied after the
# shards complete:
#
#   kubectl apply -f lfbuild-indexed-job.yaml          # creates both Jobs; merge waits (suspend)
#   kubectl wait --for=condition=complete job/lfbuild-shards --timeout=24h
#   kubectl patch job lfbuild-merge -p '{"spec":{"suspend":false}}'
#
# Both need a ReadWriteMany volume holding the mesh, the parts and the output
# (claim "lightfield-data" below) and an image with lfbuild in /usr/bin (the
# .deb of `cpack -G DEB`). N appears three times: completions, parallelism (at
# most N), and the "/4" of --shard and the merge's list; keep them equal.
# Not exercised by the test suite (no cluster here): tests/slurm covers the
# same shard/merge contract through Slurm.
apiVersion: batch/v1
kind: Job
metadata:
  name: lfbuild-shards
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimit: 8
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: lightfield:latest
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec lfbuild 2sp --scene /data/meshes/dragon.ply --max-level 5
              --quiet --json --shard "${JOB_COMPLETION_INDEX}/4"
              -o "/data/parts/part-${JOB_COMPLETION_INDEX}.lfp"
          resources:
            requests: {cpu: "2", memory: 4Gi}
          volumeMounts:
            - {name: data, mountPath: /data}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: lightfield-data}
---
apiVersion: batch/v1
kind: Job
metadata:
  name: lfbuild-merge
spec:
  suspend: true
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: lightfield:latest
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec lfbuild merge /data/parts/part-0.lfp /data/parts/part-1.lfp
              /data/parts/part-2.lfp /data/parts/part-3.lfp
              --threads 2 --quiet --json -o /data/models/dragon.lfm
          resources:
            requests: {cpu: "2", memory: 8Gi}
          volumeMounts:
            - {name: data, mountPath: /data}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: lightfield-data}
