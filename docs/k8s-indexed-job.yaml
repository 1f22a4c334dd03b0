# The scenario catalog (or a sweep's variants folder) as a Kubernetes Indexed Job: N pods, pod i runs
# shard i+1 of N (JOB_COMPLETION_INDEX is 0-based, --shard is 1-based), each writing its own folder
# on a shared volume; then a second Job merges the shards into one summary.json and junit.xml.
#
#   kubectl apply -f docs/k8s-indexed-job.yaml            (both Jobs; the merge waits for the shards)
#   kubectl logs job/cargotwin-merge                      (the merged result)
#
# A shard whose scenarios fail still completes (its failures are in its summary.json and the merge's
# exit status); only an input or internal error (exit 2, 3) fails the pod. The image is the repository
# built with scripts/setup.sh, cmake and the cargotwin target, with cargotwin on PATH. Give each run
# an empty /results (a fresh claim, or delete the Jobs and the claim between runs): the merge waits for
# the shards' summary.json files and must not find an earlier run's.
apiVersion: batch/v1
kind: Job
metadata:
  name: cargotwin-catalog
spec:
  completionMode: Indexed
  completions: 4                 # N: the number of shards
  parallelism: 4
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: registry.example.com/cargotwin:latest
          workingDir: /opt/cargotwin
          command: ["/bin/sh", "-c"]
          args:
            - |
              cargotwin batch scenarios/catalog -j2 --shard $((JOB_COMPLETION_INDEX+1))/4 --out /results/shard-$JOB_COMPLETION_INDEX
              rc=$?
              echo $rc > /results/shard-$JOB_COMPLETION_INDEX/exit_code
              [ $rc -le 1 ]
          resources:
            requests: { cpu: "2", memory: 1Gi }
            limits: { cpu: "2", memory: 2Gi }
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: cargotwin-results }
---
# the merge: waits until every shard wrote its summary.json, then joins them
apiVersion: batch/v1
kind: Job
metadata:
  name: cargotwin-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.com/cargotwin:latest
          workingDir: /opt/cargotwin
          command: ["/bin/sh", "-c"]
          args:
            - |
              for i in 0 1 2 3; do
                until [ -f /results/shard-$i/summary.json ]; do sleep 10; done
              done
              cargotwin merge /results/shard-0 /results/shard-1 /results/shard-2 /results/shard-3 --out /results/merged --junit /results/junit.xml
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: cargotwin-results }
---
# the shared volume: every pod writes its own folder (ReadWriteMany, e.g. NFS or CephFS)
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: cargotwin-results
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests: { storage: 5Gi }
