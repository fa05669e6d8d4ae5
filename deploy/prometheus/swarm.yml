# Prometheus' scrape configuration for the swarm stack (deploy/swarm/stack.yml mounts it at
# /etc/prometheus/prometheus.yml). The planner runs with endpoint_mode dnsrr, so
# `tasks.planner` has one A record per running task: every replica is its own target, found
# again as tasks come and go (a killed task drops out, its replacement comes in).
# Ports: the binaries' --metrics-listen in the stack (9464 planner, 9465 sim); checked against
# the stack by tests/deploy.rs.
global:
  scrape_interval: 5s
  scrape_timeout: 4s
  evaluation_interval: 15s

scrape_configs:
  - job_name: planner
    dns_sd_configs:
      - names: ["tasks.planner"]
        type: A
        port: 9464
        refresh_interval: 5s

  - job_name: sim
    dns_sd_configs:
      - names: ["tasks.sim"]
        type: A
        port: 9465
        refresh_interval: 5s
