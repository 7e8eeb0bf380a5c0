# One sweep as a Kubernetes Indexed Job: completion index I of N runs shard I/N into the shared
# volume; afterwards `cubli merge /results/shard-* --out /results/all` joins them.
#
#   podman build -t cubli -f deploy/Containerfile .    (or docker build; the light build, no viewer)
#   kubectl apply -f deploy/kubernetes/sweep-job.yaml
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: cubli-results
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 5Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: cubli-sweep
spec:
  completionMode: Indexed
  completions: 20
  parallelism: 20
  backoffLimit: 3
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: sweep
          image: cubli:latest
          command: ["/bin/sh", "-c"]
          # JOB_COMPLETION_INDEX is set by Kubernetes for Indexed Jobs; the count is `completions`.
          args:
            - >-
              DIR=/results/shard-$JOB_COMPLETION_INDEX;
              RESUME=; { [ -f $DIR/trials.csv ] || [ -f $DIR/sweep.json ]; } && RESUME=--resume;
              exec cubli sweep /opt/cubli/scenes/sweeps/mismatch-monte-carlo.ron
              --shard $JOB_COMPLETION_INDEX/20 --jobs 2 --out $DIR $RESUME
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: cubli-results
