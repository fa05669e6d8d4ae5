# The taskspace services on Docker Swarm: three planner replicas the client balances over
# itself, the sim bridge, Prometheus scraping every task, and the demo client run once.
#
#   docker build -t taskspace:local .                                   # the top-level Dockerfile
#   docker build -t taskspace-prometheus:local deploy/prometheus
#   docker swarm init --advertise-addr 127.0.0.1                        # once, if no swarm yet
#   docker stack deploy --resolve-image never -c deploy/swarm/stack.yml taskspace
#
# The images are local, not in a registry: `--resolve-image never` keeps the CLI from asking a
# registry for their digests, and a one-node swarm runs them from the engine's own store (a
# swarm of several nodes needs them pushed to a registry every node can pull from).
#
# The planner's endpoint_mode is dnsrr: no virtual IP, so `planner` and `tasks.planner` resolve
# to one A record per running, healthy task, and the client (`dns:///tasks.planner:50051`)
# re-resolves them every few seconds and spreads its requests over all of them. A VIP would pin
# each HTTP/2 connection, and so every request of a client, to one replica. dnsrr cannot publish
# ports through the routing mesh: clients run on the `net` network (attachable, so a
# `docker run --network taskspace_net ...` can join it; scripts/swarm-check.sh does).
#
# The sim and Prometheus are dnsrr too: one replica each, reached directly at its task's address.
# For gRPC's long-lived connections that avoids IPVS's idle timeout on a VIP, and on this
# project's engine (a sandboxed 20.10) a VIP does not route at all, only task addresses do.
#
# Checked offline by tests/deploy.rs (every command against the binaries' CLIs, ports against
# deploy/prometheus/swarm.yml) and on an engine by scripts/swarm-check.sh.
# Kept to plain block YAML (no anchors, no multi-line strings) so that test can read it.
version: "3.8"

services:
  planner:
    image: taskspace:local
    # --max-jobs: by default a replica admits twice its cores (here its 1-CPU limit: 2) and
    # refuses more with RESOURCE_EXHAUSTED. Plans are anytime and end by their deadline, so
    # more at once share the CPU and give each a smaller search, not a later answer: 32 lets
    # three replicas take 64 plans at once (scripts/swarm-check.sh sends that many).
    command: ["taskspace-planner", "--listen", "0.0.0.0:50051", "--metrics-listen", "0.0.0.0:9464", "--max-jobs", "32"]
    healthcheck:
      test: ["CMD", "taskspace-planner", "probe", "--addr", "http://127.0.0.1:50051"]
      interval: 5s
      timeout: 5s
      start_period: 10s
      retries: 6
    stop_grace_period: 10s
    networks:
      - net
    deploy:
      replicas: 3
      endpoint_mode: dnsrr
      resources:
        limits:
          cpus: "1.0"
          memory: 512M
        reservations:
          cpus: "0.25"
          memory: 128M
      # One task at a time, the new one started (and healthy) before the old one stops; a task
      # that does not become healthy within `monitor` rolls the whole service back.
      update_config:
        parallelism: 1
        delay: 5s
        order: start-first
        failure_action: rollback
        monitor: 30s
        max_failure_ratio: 0
      rollback_config:
        parallelism: 1
        order: start-first
        failure_action: pause
        monitor: 30s
      restart_policy:
        condition: any
        delay: 2s
        window: 30s

  sim:
    image: taskspace:local
    command: ["taskspace-sim", "serve", "--listen", "0.0.0.0:50052", "--metrics-listen", "0.0.0.0:9465"]
    healthcheck:
      test: ["CMD", "taskspace-sim", "probe", "--addr", "http://127.0.0.1:50052"]
      interval: 5s
      timeout: 5s
      start_period: 10s
      retries: 6
    stop_grace_period: 10s
    networks:
      - net
    deploy:
      # One replica: the bridge keeps its worlds in memory, so a client must reach the same one.
      replicas: 1
      endpoint_mode: dnsrr
      resources:
        limits:
          cpus: "1.0"
          memory: 512M
        reservations:
          cpus: "0.1"
          memory: 64M
      restart_policy:
        condition: any
        delay: 2s
        window: 30s

  prometheus:
    image: taskspace-prometheus:local
    command: ["--config.file=/etc/prometheus/prometheus.yml", "--storage.tsdb.path=/prometheus", "--storage.tsdb.retention.time=2d", "--web.listen-address=0.0.0.0:9090"]
    configs:
      - source: prometheus
        target: /etc/prometheus/prometheus.yml
    volumes:
      - prometheus-data:/prometheus
    networks:
      - net
    deploy:
      replicas: 1
      endpoint_mode: dnsrr
      resources:
        limits:
          cpus: "0.5"
          memory: 512M
        reservations:
          cpus: "0.05"
          memory: 64M
      restart_policy:
        condition: any
        delay: 5s

  demo:
    image: taskspace:local
    command: ["taskspace", "run", "scenarios/clean.json", "--planner", "dns:///tasks.planner:50051", "--sim", "http://sim:50052", "--report", "/out"]
    # A named volume starts as a copy of the image's /out, owned by the image's user: the demo
    # runs as that user (no root, unlike compose's bind mount of ./out).
    volumes:
      - demo-out:/out
    healthcheck:
      disable: true
    networks:
      - net
    deploy:
      replicas: 1
      resources:
        limits:
          cpus: "1.0"
          memory: 512M
        reservations:
          cpus: "0.05"
          memory: 64M
      # Runs once to success: swarm has no depends_on, so the demo may start before any planner
      # task is up (its name then does not resolve yet) and is started again after a failure,
      # a few times at most; never after it succeeded. Read its outcome with
      # `docker service ps taskspace_demo` and `docker service logs taskspace_demo`.
      restart_policy:
        condition: on-failure
        delay: 10s
        max_attempts: 6

networks:
  net:
    driver: overlay
    attachable: true

volumes:
  prometheus-data:
  demo-out:

configs:
  prometheus:
    file: ../prometheus/swarm.yml
