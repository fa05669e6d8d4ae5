# Prometheus for the taskspace deployments, from Debian's own package (bookworm: Prometheus
# 2.42), so it builds where only Debian's mirror is reachable: no registry image is pulled but
# debian:bookworm-slim (docker/make_base_images.sh makes it where there is no registry).
# It also carries curl and jq: scripts/swarm-check.sh runs it on the stack's network to read
# each task's /metrics and Prometheus' targets API, and `promtool` to check both scrape configs.
#
#   docker build -t taskspace-prometheus:local deploy/prometheus
#
# The configuration is not baked in: the swarm stack mounts deploy/prometheus/swarm.yml as a
# swarm config, Kubernetes mounts deploy/prometheus/k8s.yml from a ConfigMap, both at
# /etc/prometheus/prometheus.yml (Debian's default file is there until then).
FROM debian:bookworm-slim
RUN apt-get update -q \
 && apt-get install -y -q --no-install-recommends prometheus curl jq ca-certificates \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin \
 && mkdir -p /prometheus \
 && chown 65534:65534 /prometheus
# nobody:nogroup, numeric so that Kubernetes' runAsNonRoot can verify it (as the official image).
USER 65534:65534
WORKDIR /prometheus
EXPOSE 9090
HEALTHCHECK --interval=5s --timeout=5s --start-period=10s --retries=6 \
    CMD ["curl", "-fsS", "-o", "/dev/null", "http://127.0.0.1:9090/-/ready"]
ENTRYPOINT ["/usr/bin/prometheus"]
CMD ["--config.file=/etc/prometheus/prometheus.yml", "--storage.tsdb.path=/prometheus", \
     "--web.listen-address=0.0.0.0:9090"]
