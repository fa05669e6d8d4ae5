//! The orchestrator files under `deploy/`, checked without an orchestrator (a module of
//! `docker_files.rs`, whose readers and `check_argv` it uses):
//! - every Kubernetes manifest in `deploy/k8s/` is valid against the Kubernetes schemas of a
//!   fixed version, strictly (no unknown field), by the PyPI package `kubernetes-validate`
//!   (pinned; `.ci/run` installs it into `target/kubernetes-validate/`), every document of it
//!   found and passed; the tool's absence fails the test;
//! - every command line of the swarm stack and of the manifests (containers and init
//!   containers, health probes) is accepted by its binary's clap definition;
//! - the swarm stack: three planner replicas on `dnsrr` behind health checks, rolling
//!   start-first updates that roll back, limits and reservations, the demo run once on the
//!   planner's `tasks.` name over an attachable overlay network, Prometheus' config the file in
//!   `deploy/prometheus/`, whose targets are the tasks' metrics ports;
//! - Kubernetes: gRPC probes on the listen ports (the empty service name, which the servers
//!   report SERVING: run here on real servers), the metrics ports named, a headless Service,
//!   the PodDisruptionBudget and HorizontalPodAutoscaler on the planner, the image's user and a
//!   restricted security context on every container, the demo's report on an emptyDir, the
//!   Prometheus ConfigMap the same text as `deploy/prometheus/k8s.yml`, and the kustomization
//!   listing every manifest in one namespace.

use super::{check_argv, dockerfile, flag, host_port, read};
use serde::Deserialize;
use serde_yaml_ng::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The validator and the Kubernetes version the manifests are held to.
const KUBERNETES_VALIDATE: &str = "kubernetes-validate";
const KUBERNETES_VALIDATE_VERSION: &str = "1.37.0";
const KUBERNETES_VERSION: &str = "1.33.0";
/// Where `.ci/run` installs it (a venv), relative to the workspace.
const KUBERNETES_VALIDATE_VENV: &str = "target/kubernetes-validate";
const STACK: &str = "deploy/swarm/stack.yml";
const K8S: &str = "deploy/k8s";
const KUSTOMIZATION: &str = "kustomization.yaml";
/// The image the taskspace services run, in both deployments.
const IMAGE: &str = "taskspace:local";
/// The servers: binary, gRPC port, metrics port (the binaries' --metrics-listen here).
const METRICS: [(&str, u16, u16); 2] = [
    ("taskspace-planner", 50051, 9464),
    ("taskspace-sim", 50052, 9465),
];

fn yaml(rel: &str) -> Value {
    serde_yaml_ng::from_str(&read(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// The non-empty documents of a multi-document YAML text.
fn documents(text: &str) -> Result<Vec<Value>, String> {
    let docs = serde_yaml_ng::Deserializer::from_str(text).map(Value::deserialize);
    let docs: Result<Vec<Value>, _> = docs.collect();
    let docs = docs.map_err(|e| e.to_string())?;
    Ok(docs.into_iter().filter(|d| !d.is_null()).collect())
}

/// A sequence of strings (`[]` when absent).
fn strings(v: &Value) -> Vec<String> {
    let items = v.as_sequence().map(Vec::as_slice).unwrap_or_default();
    let s = |i: &Value| {
        i.as_str()
            .map(String::from)
            .unwrap_or_else(|| panic!("{i:?}"))
    };
    items.iter().map(s).collect()
}

fn text(v: &Value) -> &str {
    v.as_str().unwrap_or_default()
}

// kubernetes-validate ------------------------------------------------------------------------
/// The installed validator: $KUBERNETES_VALIDATE, the venv under `target/` (made here on first
/// use, as `.ci/run` does, so the README's test command needs no setup but python3 and PyPI),
/// or PATH's.
fn validator() -> PathBuf {
    static FOUND: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    FOUND.get_or_init(find_or_install).clone()
}

fn find_or_install() -> PathBuf {
    let venv = Path::new(super::ROOT).join(KUBERNETES_VALIDATE_VENV);
    let in_venv = venv.join("bin").join(KUBERNETES_VALIDATE);
    let candidates = [
        std::env::var_os("KUBERNETES_VALIDATE").map(PathBuf::from),
        Some(in_venv.clone()),
        Some(PathBuf::from(KUBERNETES_VALIDATE)),
    ];
    for p in candidates.into_iter().flatten() {
        if let Some(v) = version_of(&p) {
            assert_eq!(v, KUBERNETES_VALIDATE_VERSION, "{}: version", p.display());
            return p;
        }
    }
    install(&venv);
    assert_eq!(
        version_of(&in_venv).as_deref(),
        Some(KUBERNETES_VALIDATE_VERSION),
        "{KUBERNETES_VALIDATE} installed into {}",
        venv.display()
    );
    in_venv
}

fn version_of(p: &Path) -> Option<String> {
    let out = Command::new(p).arg("--version").output().ok()?;
    Some(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// `python3 -m venv VENV && VENV/bin/pip install kubernetes-validate==VERSION`.
fn install(venv: &Path) {
    let run = |c: &mut Command, what: &str| {
        let out = c.output().unwrap_or_else(|e| panic!("{what}: {e}"));
        assert!(
            out.status.success(),
            "{what} failed (set KUBERNETES_VALIDATE to an installed {KUBERNETES_VALIDATE} \
             {KUBERNETES_VALIDATE_VERSION} instead): {}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    let _ = std::fs::remove_dir_all(venv);
    run(
        Command::new("python3").arg("-m").arg("venv").arg(venv),
        "python3 -m venv",
    );
    run(
        Command::new(venv.join("bin").join("python"))
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
            ])
            .arg(format!(
                "{KUBERNETES_VALIDATE}=={KUBERNETES_VALIDATE_VERSION}"
            )),
        "pip install kubernetes-validate",
    );
}

/// Validates the manifests at `files` strictly against the schemas of [`KUBERNETES_VERSION`]:
/// each document of each must be found and pass (an unknown kind or apiVersion is only a
/// warning to the tool, so it is counted here as a failure). Ok: the resources that passed.
fn validate(files: &[PathBuf]) -> Result<Vec<String>, String> {
    let out = Command::new(validator())
        .args(["--strict", "--kubernetes-version", KUBERNETES_VERSION])
        .args(files)
        .output()
        .expect("kubernetes-validate runs");
    let said =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    let mut problems: Vec<String> = said
        .lines()
        .filter(|l| !l.starts_with("INFO "))
        .map(String::from)
        .collect();
    let mut passed = Vec::new();
    for f in files {
        let name = f.display().to_string();
        let docs = documents(&std::fs::read_to_string(f).expect("manifest"))
            .map_err(|e| e + " in " + &name)?;
        let ok: Vec<&str> = said
            .lines()
            .filter(|l| l.starts_with(&format!("INFO {name} passed for resource ")))
            .collect();
        if ok.len() != docs.len() {
            problems.push(format!(
                "{name}: {} of {} documents passed",
                ok.len(),
                docs.len()
            ));
        }
        passed.extend(
            ok.iter()
                .map(|l| l.split_whitespace().nth(5).unwrap_or("?").to_string()),
        );
    }
    if !out.status.success() {
        problems.push(format!("{KUBERNETES_VALIDATE} exited {}", out.status));
    }
    if problems.is_empty() {
        Ok(passed)
    } else {
        Err(problems.join("\n"))
    }
}

/// Every manifest in `deploy/k8s/` but the kustomization (a kustomize file, not a resource).
fn manifests() -> Vec<String> {
    let dir = Path::new(super::ROOT).join(K8S);
    let names = std::fs::read_dir(&dir)
        .expect("deploy/k8s")
        .map(|e| e.expect("entry").file_name());
    let names = names.map(|n| n.to_string_lossy().into_owned());
    let mut yaml: Vec<String> = names
        .filter(|n| (n.ends_with(".yaml") || n.ends_with(".yml")) && n != KUSTOMIZATION)
        .collect();
    yaml.sort();
    yaml
}

/// Every object of every manifest, with its file.
fn objects() -> Vec<(String, Value)> {
    let docs = |f: String| {
        let d = documents(&read(&format!("{K8S}/{f}"))).unwrap_or_else(|e| panic!("{f}: {e}"));
        d.into_iter().map(move |o| (f.clone(), o))
    };
    manifests().into_iter().flat_map(docs).collect()
}

fn object<'a>(all: &'a [(String, Value)], kind: &str, name: &str) -> &'a Value {
    let found = all
        .iter()
        .find(|(_, o)| text(&o["kind"]) == kind && text(&o["metadata"]["name"]) == name);
    &found
        .unwrap_or_else(|| panic!("no {kind} {name} in {K8S}"))
        .1
}

#[test]
fn every_kubernetes_manifest_is_valid_against_the_schemas() {
    let files: Vec<PathBuf> = manifests()
        .iter()
        .map(|f| Path::new(super::ROOT).join(K8S).join(f))
        .collect();
    assert!(files.len() >= 6, "{K8S}: only {files:?}");
    let passed = validate(&files)
        .unwrap_or_else(|e| panic!("{K8S} is not valid Kubernetes {KUBERNETES_VERSION}:\n{e}"));
    let want = "namespace/taskspace deployment/planner service/planner poddisruptionbudget/planner \
                horizontalpodautoscaler/planner deployment/sim service/sim job/demo configmap/prometheus";
    for w in want.split_whitespace() {
        assert!(passed.iter().any(|p| p == w), "no {w} among {passed:?}");
    }
}

#[test]
fn the_validator_refuses_broken_manifests() {
    let dir = std::env::temp_dir().join(format!("taskspace-deploy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp folder");
    let good = "apiVersion: v1\nkind: Service\nmetadata:\n  name: x\nspec:\n  clusterIP: None\n";
    let bad = [
        ("unknown-field", format!("{good}  portz: []\n")),
        ("unknown-version", good.replace("apiVersion: v1", "apiVersion: v9")),
        ("wrong-type", "apiVersion: apps/v1\nkind: Deployment\nmetadata:\n  name: x\nspec:\n  selector: {}\n  template:\n    spec:\n      containers:\n        - name: a\n          readinessProbe:\n            grpc:\n              port: grpc\n".into()),
        ("second-document", format!("{good}---\n{good}  bogus: 1\n")),
        ("no-kind", "apiVersion: v1\nmetadata:\n  name: x\n".into()),
    ];
    let write = |name: &str, body: &str| {
        let p = dir.join(format!("{name}.yaml"));
        std::fs::write(&p, body).expect("write");
        p
    };
    let ok = validate(&[write("good", good)]);
    assert_eq!(ok, Ok(vec!["service/x".to_string()]), "a good manifest");
    for (name, body) in bad {
        let refused = validate(&[write(name, &body)]);
        assert!(refused.is_err(), "{name}: accepted {refused:?}");
    }
    std::fs::remove_dir_all(&dir).expect("rm temp folder");
}

#[test]
fn the_kustomization_lists_every_manifest_in_one_namespace() {
    let k = yaml(&format!("{K8S}/{KUSTOMIZATION}"));
    assert_eq!(text(&k["kind"]), "Kustomization");
    let mut listed = strings(&k["resources"]);
    listed.sort();
    assert_eq!(listed, manifests(), "{KUSTOMIZATION} resources");
    let ns = text(&k["namespace"]);
    let all = objects();
    object(&all, "Namespace", ns);
    for (f, o) in &all {
        let mine = text(&o["metadata"]["namespace"]);
        let ok = text(&o["kind"]) == "Namespace" || mine == ns;
        assert!(
            ok,
            "{f}: {} {} in namespace {mine:?}, not {ns}",
            text(&o["kind"]),
            text(&o["metadata"]["name"])
        );
    }
}

// The swarm stack ---------------------------------------------------------------------------
/// The stack's services, as `docker stack deploy` reads them.
fn stack() -> BTreeMap<String, Value> {
    let file = yaml(STACK);
    assert_eq!(
        text(&file["version"]),
        "3.8",
        "{STACK}: compose file format"
    );
    serde_yaml_ng::from_value(file["services"].clone()).expect("stack services")
}

/// A compose service's command, then its health test less the `CMD`, if any.
fn stack_lines(s: &Value) -> Vec<Vec<String>> {
    let mut lines = vec![strings(&s["command"])];
    let test = strings(&s["healthcheck"]["test"]);
    if let Some(probe) = test.strip_prefix(&["CMD".to_string()]) {
        lines.push(probe.to_vec());
    }
    lines
}

/// A pod template's containers and init containers: (name, argv, the container).
fn containers(pod: &Value) -> Vec<(String, Vec<String>, &Value)> {
    let all = [&pod["initContainers"], &pod["containers"]];
    let all = all.into_iter().filter_map(Value::as_sequence).flatten();
    // No `command`: the image's ENTRYPOINT (docker/entrypoint.sh) execs the args as given.
    let argv = |c: &Value| [strings(&c["command"]), strings(&c["args"])].concat();
    all.map(|c| (text(&c["name"]).to_string(), argv(c), c))
        .collect()
}

/// The pod template of a Deployment or Job.
fn pod(o: &Value) -> &Value {
    &o["spec"]["template"]["spec"]
}

fn pods(all: &[(String, Value)]) -> Vec<(String, &Value)> {
    let with_pods = all
        .iter()
        .filter(|(_, o)| ["Deployment", "Job"].contains(&text(&o["kind"])));
    with_pods
        .map(|(_, o)| {
            (
                format!("{} {}", text(&o["kind"]), text(&o["metadata"]["name"])),
                pod(o),
            )
        })
        .collect()
}

#[test]
fn every_deploy_command_line_is_accepted_by_its_binary() {
    let mut results = Vec::new();
    for (name, s) in &stack() {
        if text(&s["image"]) == IMAGE {
            let lines = stack_lines(s);
            results.extend(
                lines
                    .iter()
                    .map(|l| check_argv(l).map_err(|e| format!("{STACK} {name}: {e}"))),
            );
        }
    }
    let all = objects();
    for (what, pod) in pods(&all) {
        for (name, argv, c) in containers(pod) {
            if text(&c["image"]) == IMAGE {
                results.push(check_argv(&argv).map_err(|e| format!("{K8S} {what} {name}: {e}")));
            }
        }
    }
    assert!(results.len() >= 10, "{} command lines only", results.len());
    let errors: Vec<String> = results.into_iter().filter_map(Result::err).collect();
    assert!(errors.is_empty(), "{}", errors.join("\n"));
}

#[test]
fn the_swarm_stack_balances_rolls_and_scrapes_the_planner_replicas() {
    let services = stack();
    let service = |n: &str| services.get(n).unwrap_or_else(|| panic!("{STACK}: no {n}"));
    let (planner, sim, demo) = (service("planner"), service("sim"), service("demo"));
    // Three healthy replicas without a VIP, updated one at a time (the new one first), rolled
    // back on failure, restarted when they die, with limits and reservations.
    let d = &planner["deploy"];
    assert_eq!(d["replicas"].as_u64(), Some(3), "planner replicas");
    assert_eq!(text(&d["endpoint_mode"]), "dnsrr", "planner endpoint_mode");
    let u = &d["update_config"];
    let update = (
        u["parallelism"].as_u64(),
        text(&u["order"]),
        text(&u["failure_action"]),
    );
    assert_eq!(
        update,
        (Some(1), "start-first", "rollback"),
        "planner update_config"
    );
    assert!(
        !d["restart_policy"]["condition"].is_null(),
        "planner restart_policy"
    );
    for (name, s) in &services {
        let r = &s["deploy"]["resources"];
        let both = ["limits", "reservations"]
            .iter()
            .all(|k| !r[k]["cpus"].is_null() && !r[k]["memory"].is_null());
        assert!(both, "{name}: limits and reservations of cpus and memory");
        assert_eq!(strings(&s["networks"]), ["net"], "{name}: networks");
        assert!(
            !s["image"].is_null() && s["build"].is_null(),
            "{name}: a local image, not `build`"
        );
        assert!(
            s["ports"].is_null(),
            "{name}: ports (dnsrr cannot publish through the mesh; clients join `net`)"
        );
    }
    let net = &yaml(STACK)["networks"]["net"];
    assert_eq!(
        (text(&net["driver"]), net["attachable"].as_bool()),
        ("overlay", Some(true)),
        "network net"
    );
    // The servers listen on their ports, probe themselves there, and serve metrics.
    for ((name, s), (bin, port, metrics)) in [("planner", planner), ("sim", sim)]
        .into_iter()
        .zip(METRICS)
    {
        let lines = stack_lines(s);
        assert_eq!(lines.len(), 2, "{name}: a command and a CMD health test");
        let (cmd, probe) = (&lines[0], &lines[1]);
        assert_eq!(
            (cmd[0].as_str(), probe[0].as_str(), probe[1].as_str()),
            (bin, bin, "probe"),
            "{name}"
        );
        assert_eq!(
            host_port(flag(cmd, "--listen")),
            ("0.0.0.0", port),
            "{name} --listen"
        );
        assert_eq!(
            host_port(flag(probe, "--addr")),
            ("127.0.0.1", port),
            "{name} probe --addr"
        );
        assert_eq!(
            host_port(flag(cmd, "--metrics-listen")),
            ("0.0.0.0", metrics),
            "{name} --metrics-listen"
        );
    }
    // The demo: once, on every planner task (the client balances over `tasks.planner`'s records).
    let argv = &stack_lines(demo)[0];
    assert_eq!(argv[..2], ["taskspace", "run"], "the demo");
    assert_eq!(
        flag(argv, "--planner"),
        "dns:///tasks.planner:50051",
        "demo --planner"
    );
    assert_eq!(host_port(flag(argv, "--sim")), ("sim", 50052), "demo --sim");
    // Once to success: started again only after a failure (swarm has no depends_on: the first
    // try may come before any planner task is up), a bounded number of times.
    let restart = &demo["deploy"]["restart_policy"];
    let once = (
        text(&restart["condition"]),
        restart["max_attempts"].as_u64(),
    );
    assert!(
        once.0 == "none" || (once.0 == "on-failure" && once.1.is_some_and(|n| n > 0 && n <= 10)),
        "the demo's restart_policy: {once:?}, not once to success"
    );
    // The servers are reached at their tasks' addresses (no VIP: IPVS's idle timeout cuts
    // long gRPC connections, and on some engines a VIP does not route at all).
    for name in ["planner", "sim", "prometheus"] {
        let mode = text(&service(name)["deploy"]["endpoint_mode"]);
        assert_eq!(mode, "dnsrr", "{name}: endpoint_mode");
    }
    let out = strings(&demo["volumes"])
        .iter()
        .any(|v| v.ends_with(&format!(":{}", flag(argv, "--report"))));
    assert!(out, "the demo's --report is not a volume");
    // Prometheus reads deploy/prometheus/swarm.yml, whose targets are every task's metrics port.
    let prom = service("prometheus");
    let (config, target) = (&prom["configs"][0]["source"], &prom["configs"][0]["target"]);
    let flag_file = format!("--config.file={}", text(target));
    assert!(
        strings(&prom["command"]).contains(&flag_file),
        "prometheus: not {flag_file}"
    );
    let source = &yaml(STACK)["configs"][text(config)]["file"];
    let file = Path::new(STACK)
        .parent()
        .expect("deploy/swarm")
        .join(text(source));
    let file = super::normalise(&file);
    assert_eq!(file, "deploy/prometheus/swarm.yml", "prometheus config");
    let scrape = yaml(&file);
    let jobs = scrape["scrape_configs"]
        .as_sequence()
        .expect("scrape_configs");
    for (name, (_, _, port)) in ["planner", "sim"].into_iter().zip(METRICS) {
        let job = jobs
            .iter()
            .find(|j| text(&j["job_name"]) == name)
            .unwrap_or_else(|| panic!("no job {name}"));
        let sd = &job["dns_sd_configs"][0];
        let got = (
            strings(&sd["names"]),
            text(&sd["type"]),
            sd["port"].as_u64(),
        );
        assert_eq!(
            got,
            (vec![format!("tasks.{name}")], "A", Some(port.into())),
            "{file}: job {name}"
        );
    }
}

// Kubernetes --------------------------------------------------------------------------------
/// What every container of every pod must have, as a list of what it lacks.
fn restricted(what: &str, pod: &Value, uid: u64) -> Vec<String> {
    let mut lacks = Vec::new();
    let p = &pod["securityContext"];
    let pod_ok = p["runAsNonRoot"].as_bool() == Some(true) && p["runAsUser"].as_u64() == Some(uid);
    let seccomp = |sc: &Value| text(&sc["seccompProfile"]["type"]) == "RuntimeDefault";
    if !pod_ok || !seccomp(p) {
        lacks.push(format!(
            "{what}: pod securityContext runAsNonRoot, runAsUser {uid}, seccomp RuntimeDefault"
        ));
    }
    for (name, _, c) in containers(pod) {
        let s = &c["securityContext"];
        let ok = s["runAsNonRoot"].as_bool() == Some(true)
            && s["runAsUser"].as_u64() == Some(uid)
            && s["readOnlyRootFilesystem"].as_bool() == Some(true)
            && s["allowPrivilegeEscalation"].as_bool() == Some(false)
            && strings(&s["capabilities"]["drop"]) == ["ALL"]
            && seccomp(s);
        if !ok {
            lacks.push(format!("{what} {name}: securityContext"));
        }
        let r = &c["resources"];
        let sized = ["requests", "limits"]
            .iter()
            .all(|k| !r[k]["cpu"].is_null() && !r[k]["memory"].is_null());
        if !sized {
            lacks.push(format!("{what} {name}: cpu and memory requests and limits"));
        }
    }
    lacks
}

/// The image's user, from the Dockerfile's `useradd --uid N`.
fn image_uid() -> u64 {
    let (_, run) = dockerfile();
    let words: Vec<String> = run
        .runs
        .iter()
        .flat_map(|r| r.split_whitespace().map(String::from).collect::<Vec<_>>())
        .collect();
    let uid = words
        .windows(2)
        .find(|w| w[0] == "--uid")
        .map(|w| w[1].parse().expect("a numeric uid"));
    uid.expect("the Dockerfile's useradd --uid")
}

#[test]
fn kubernetes_probes_ports_security_and_scaling_agree() {
    let all = objects();
    let uid = image_uid();
    // The image's user, non-root, read-only, no capabilities, on every taskspace container; the
    // same restrictions (its own user) on Prometheus.
    let mut lacks = Vec::new();
    for (what, pod) in pods(&all) {
        let mine = containers(pod)
            .iter()
            .all(|(_, _, c)| text(&c["image"]) == IMAGE);
        let want = if mine {
            uid
        } else {
            pod["securityContext"]["runAsUser"].as_u64().unwrap_or(0)
        };
        assert!(want != 0, "{what}: runs as root");
        lacks.extend(restricted(&what, pod, want));
    }
    assert!(lacks.is_empty(), "{}", lacks.join("\n"));
    // Each server: its gRPC probes (readiness and liveness, the empty service name) on its
    // listen port, its metrics port named `metrics`, and a Service with both ports.
    for ((name, (bin, port, metrics)), replicas) in
        ["planner", "sim"].into_iter().zip(METRICS).zip([3, 1])
    {
        let d = object(&all, "Deployment", name);
        assert_eq!(
            d["spec"]["replicas"].as_u64(),
            Some(replicas),
            "{name} replicas"
        );
        let labels = &d["spec"]["template"]["metadata"]["labels"];
        assert_eq!(
            &d["spec"]["selector"]["matchLabels"]["app.kubernetes.io/name"],
            &labels["app.kubernetes.io/name"]
        );
        let cs = containers(pod(d));
        let (_, argv, c) = cs
            .iter()
            .find(|(_, a, _)| a.first().map(String::as_str) == Some(bin))
            .expect("the server's container");
        assert_eq!(
            host_port(flag(argv, "--listen")),
            ("0.0.0.0", port),
            "{name} --listen"
        );
        assert_eq!(
            host_port(flag(argv, "--metrics-listen")),
            ("0.0.0.0", metrics),
            "{name} --metrics-listen"
        );
        for probe in ["readinessProbe", "livenessProbe"] {
            let g = &c[probe]["grpc"];
            assert_eq!(
                (g["port"].as_u64(), g["service"].as_str()),
                (Some(port.into()), None),
                "{name} {probe}: grpc on {port}, service \"\""
            );
        }
        let ports = c["ports"].as_sequence().expect("container ports");
        let named = |n: &str| {
            ports
                .iter()
                .find(|p| text(&p["name"]) == n)
                .and_then(|p| p["containerPort"].as_u64())
        };
        assert_eq!(
            (named("grpc"), named("metrics")),
            (Some(port.into()), Some(metrics.into())),
            "{name} ports"
        );
        let s = object(&all, "Service", name);
        assert_eq!(
            &s["spec"]["selector"], &d["spec"]["selector"]["matchLabels"],
            "Service {name} selector"
        );
        let sp = s["spec"]["ports"].as_sequence().expect("Service ports");
        let to = |n: &str| {
            sp.iter()
                .find(|p| text(&p["targetPort"]) == n)
                .and_then(|p| p["port"].as_u64())
        };
        assert_eq!(
            (to("grpc"), to("metrics")),
            (Some(port.into()), Some(metrics.into())),
            "Service {name} ports"
        );
    }
    // Headless: the client balances over every ready pod itself; a PDB and an HPA on CPU.
    let planner = object(&all, "Deployment", "planner");
    let selector = &planner["spec"]["selector"];
    assert_eq!(
        text(&object(&all, "Service", "planner")["spec"]["clusterIP"]),
        "None",
        "planner Service: headless"
    );
    let pdb = object(&all, "PodDisruptionBudget", "planner");
    assert_eq!(&pdb["spec"]["selector"], selector, "PDB selector");
    let hpa = object(&all, "HorizontalPodAutoscaler", "planner");
    assert_eq!(text(&hpa["apiVersion"]), "autoscaling/v2");
    assert_eq!(
        text(&hpa["spec"]["scaleTargetRef"]["name"]),
        "planner",
        "HPA target"
    );
    let min = hpa["spec"]["minReplicas"].as_u64();
    assert_eq!(min, planner["spec"]["replicas"].as_u64(), "HPA minReplicas");
    assert_eq!(
        text(&hpa["spec"]["metrics"][0]["resource"]["name"]),
        "cpu",
        "HPA metric"
    );
    // The demo: on every planner pod (the headless Service's name), the sim by its Service, its
    // report on an emptyDir (the root filesystem is read-only), after both answer health.
    let job = object(&all, "Job", "demo");
    let cs = containers(pod(job));
    let (_, argv, c) = cs
        .iter()
        .find(|(n, _, _)| n == "demo")
        .expect("the demo container");
    assert_eq!(argv[..2], ["taskspace", "run"], "the demo");
    assert_eq!(
        flag(argv, "--planner"),
        "dns:///planner:50051",
        "demo --planner"
    );
    assert_eq!(host_port(flag(argv, "--sim")), ("sim", 50052), "demo --sim");
    let report = flag(argv, "--report");
    let mounts = c["volumeMounts"]
        .as_sequence()
        .expect("the demo's volumeMounts");
    let vol = mounts
        .iter()
        .find(|m| text(&m["mountPath"]) == report)
        .map(|m| text(&m["name"]));
    let vols = pod(job)["volumes"]
        .as_sequence()
        .expect("the demo's volumes");
    let empty = vols
        .iter()
        .any(|v| Some(text(&v["name"])) == vol && !v["emptyDir"].is_null());
    assert!(empty, "the demo's --report {report}: no emptyDir there");
    let waits: Vec<Vec<String>> = containers(pod(job))
        .into_iter()
        .filter(|(n, _, _)| n != "demo")
        .map(|(_, a, _)| a)
        .collect();
    for (bin, port, _) in METRICS {
        let waits_for = waits
            .iter()
            .any(|a| a[0] == bin && a[1] == "probe" && host_port(flag(a, "--addr")).1 == port);
        assert!(waits_for, "the demo does not wait for {bin}: {waits:?}");
    }
    // Prometheus: the ConfigMap is deploy/prometheus/k8s.yml, which keeps the ports named
    // `metrics` of the namespace's pods, and may list them.
    let cm = object(&all, "ConfigMap", "prometheus");
    assert_eq!(
        text(&cm["data"]["prometheus.yml"]),
        read("deploy/prometheus/k8s.yml"),
        "ConfigMap prometheus"
    );
    let scrape = yaml("deploy/prometheus/k8s.yml");
    let job = &scrape["scrape_configs"][0];
    assert_eq!(text(&job["kubernetes_sd_configs"][0]["role"]), "pod");
    let keep = job["relabel_configs"]
        .as_sequence()
        .expect("relabel_configs")
        .iter()
        .any(|r| {
            strings(&r["source_labels"]) == ["__meta_kubernetes_pod_container_port_name"]
                && text(&r["regex"]) == "metrics"
                && text(&r["action"]) == "keep"
        });
    assert!(keep, "k8s.yml keeps no port named metrics");
    let role = object(&all, "Role", "prometheus");
    let rule = &role["rules"][0];
    assert!(
        strings(&rule["resources"]).contains(&"pods".into())
            && strings(&rule["verbs"]).contains(&"watch".into()),
        "Role prometheus"
    );
}

#[test]
fn the_security_checker_refuses_what_it_should() {
    let good: Value = serde_yaml_ng::from_str(
        "securityContext: {runAsNonRoot: true, runAsUser: 7, seccompProfile: {type: RuntimeDefault}}\n\
         containers:\n  - name: a\n    securityContext: {runAsNonRoot: true, runAsUser: 7, readOnlyRootFilesystem: true, \
         allowPrivilegeEscalation: false, capabilities: {drop: [ALL]}, seccompProfile: {type: RuntimeDefault}}\n    \
         resources: {requests: {cpu: 1m, memory: 1Mi}, limits: {cpu: 1m, memory: 1Mi}}\n",
    )
    .expect("YAML");
    assert_eq!(restricted("good", &good, 7), Vec::<String>::new());
    assert_eq!(restricted("other uid", &good, 8).len(), 2);
    let text = serde_yaml_ng::to_string(&good).expect("YAML");
    for (from, to) in [
        (
            "readOnlyRootFilesystem: true",
            "readOnlyRootFilesystem: false",
        ),
        (
            "allowPrivilegeEscalation: false",
            "allowPrivilegeEscalation: true",
        ),
        ("- ALL", "- NET_RAW"),
        ("memory: 1Mi\n", "\n"),
    ] {
        assert!(text.contains(from), "{from} in {text}");
        let bad: Value = serde_yaml_ng::from_str(&text.replacen(from, to, 1)).expect("YAML");
        assert!(!restricted("bad", &bad, 7).is_empty(), "accepted with {to}");
    }
}

/// The kubelet's gRPC probe asks for the empty service name: both servers answer SERVING to it.
#[tokio::test]
async fn both_servers_report_the_empty_service_name_serving() {
    use tonic_health::pb::{
        HealthCheckRequest, health_check_response::ServingStatus, health_client::HealthClient,
    };
    let planner = taskspace_tests::start_planner(Default::default()).await;
    let sim = taskspace_tests::start_sim().await;
    for server in [&planner, &sim] {
        let channel = tonic::transport::Endpoint::from_shared(server.url.clone())
            .expect("url")
            .connect()
            .await
            .expect("connects");
        let reply = HealthClient::new(channel)
            .check(HealthCheckRequest {
                service: String::new(),
            })
            .await;
        let status = reply.expect("health answers \"\"").into_inner().status;
        assert_eq!(
            status,
            ServingStatus::Serving as i32,
            "{}: \"\"",
            server.url
        );
    }
}
