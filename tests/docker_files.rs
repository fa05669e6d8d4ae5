//! What can be checked about the container files without a Docker engine (the compose file
//! is read with a YAML crate).
//!
//! - Every command line in `docker-compose.yml` (service commands, healthcheck tests) and in
//!   the Dockerfile's CMD / HEALTHCHECK / ENTRYPOINT is accepted by its binary's own clap
//!   definition (`Cli::try_parse_from`, exported from each binary's library).
//! - Ports and service names agree between the compose file, the Dockerfile's EXPOSE, the
//!   listen addresses, the health probes and the demo's URLs.
//! - Every path the Dockerfile COPYs exists in the build context and is not excluded by
//!   `.dockerignore`; every workspace member's sources reach the build; `target/` stays out.
//! - `scripts/compose-local.sh` runs the same commands as the compose file, with the container
//!   addresses mapped to loopback.
//! - The image's ENTRYPOINT is `docker/entrypoint.sh`, which `exec`s its command: as given when
//!   started as non-root, as the owner of the report folder when started as root (run here on
//!   the host: for real as root, with `setpriv`; else the non-root path only); the compose demo
//!   starts as root by default so that its report belongs to the owner of ./out.
//! - The Dockerfile needs no registry frontend (no `# syntax=` line), ships binaries without
//!   debug info, and adds its user without `--system`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

const BINARIES: [&str; 3] = ["taskspace", "taskspace-planner", "taskspace-sim"];
/// The image's ENTRYPOINT, on PATH in the image, and the script it is copied from.
const ENTRYPOINT: &str = "taskspace-entrypoint";
const ENTRYPOINT_SRC: &str = "docker/entrypoint.sh";

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

fn read(rel: &str) -> String {
    let p = workspace().join(rel);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("reading {}: {e}", p.display()))
}

// ---------------------------------------------------------------------------------------------
// The binaries' command lines

/// Checks an exec-form command line (`[BIN, ARG...]`) with the binary's own clap definition,
/// exported from its library: what the binary would accept, without building or running it.
fn check_argv(argv: &[String]) -> Result<(), String> {
    use clap::Parser;
    let bin = argv.first().ok_or("empty command")?.as_str();
    let parsed = match bin {
        "taskspace" => taskspace_client::cli::Cli::try_parse_from(argv).map(drop),
        "taskspace-planner" => taskspace_server::cli::Cli::try_parse_from(argv).map(drop),
        "taskspace-sim" => taskspace_sim::cli::Cli::try_parse_from(argv).map(drop),
        _ => {
            return Err(format!(
                "{argv:?}: `{bin}` is not one of the image's binaries {BINARIES:?}"
            ));
        }
    };
    parsed.map_err(|e| format!("{argv:?}: clap refuses it: {e}"))
}

// ---------------------------------------------------------------------------------------------
// The Dockerfile

#[derive(Debug, Default)]
struct Stage {
    from: String,
    name: Option<String>,
    workdir: String,
    /// (sources, destination as written, workdir at that point) of COPYs from the context.
    copies: Vec<(Vec<String>, String, String)>,
    copies_from_stages: Vec<String>,
    runs: Vec<String>,
    expose: Vec<u16>,
    user: Option<String>,
    cmd: Option<Vec<String>>,
    entrypoint: Option<Vec<String>>,
    healthcheck: Option<Vec<String>>,
}

fn exec_form(rest: &str, what: &str) -> Vec<String> {
    let rest = rest.trim();
    assert!(
        rest.starts_with('['),
        "Dockerfile {what} must be in exec form (a JSON array) so it can be checked: {rest}"
    );
    let v: serde_json::Value =
        serde_json::from_str(rest).unwrap_or_else(|e| panic!("Dockerfile {what} {rest}: {e}"));
    v.as_array()
        .unwrap_or_else(|| panic!("Dockerfile {what}: not an array"))
        .iter()
        .map(|x| {
            x.as_str()
                .unwrap_or_else(|| panic!("Dockerfile {what}: not a string: {x}"))
                .to_string()
        })
        .collect()
}

fn parse_dockerfile(text: &str) -> Vec<Stage> {
    let mut logical = Vec::new();
    let mut cur = String::new();
    for line in text.lines() {
        let t = line.trim();
        if cur.is_empty() && (t.is_empty() || t.starts_with('#')) {
            continue;
        }
        if !cur.is_empty() && t.starts_with('#') {
            continue;
        }
        match t.strip_suffix('\\') {
            Some(head) => {
                cur.push_str(head);
                cur.push(' ');
            }
            None => {
                cur.push_str(t);
                logical.push(std::mem::take(&mut cur));
            }
        }
    }
    assert!(cur.is_empty(), "Dockerfile ends inside a continued line");
    let mut stages: Vec<Stage> = Vec::new();
    for l in logical {
        let (ins, rest) = l.split_once(' ').unwrap_or((&l, ""));
        let ins = ins.to_ascii_uppercase();
        if ins == "FROM" {
            let toks: Vec<&str> = rest.split_whitespace().collect();
            let name = match toks.as_slice() {
                [_, as_, n] if as_.eq_ignore_ascii_case("as") => Some(n.to_string()),
                [_] => None,
                _ => panic!("Dockerfile: FROM {rest}: unexpected form"),
            };
            stages.push(Stage {
                from: toks[0].to_string(),
                name,
                workdir: "/".into(),
                ..Stage::default()
            });
            continue;
        }
        let s = stages
            .last_mut()
            .unwrap_or_else(|| panic!("Dockerfile: {ins} before FROM"));
        match ins.as_str() {
            "WORKDIR" => {
                let w = rest.trim();
                s.workdir = if w.starts_with('/') {
                    w.to_string()
                } else {
                    format!("{}/{w}", s.workdir.trim_end_matches('/'))
                };
            }
            "COPY" | "ADD" => {
                assert_eq!(ins, "COPY", "Dockerfile: use COPY, not ADD");
                let mut toks: Vec<String> = Vec::new();
                let mut from = None;
                for t in rest.split_whitespace() {
                    if let Some(f) = t.strip_prefix("--from=") {
                        from = Some(f.to_string());
                    } else if t.starts_with("--") {
                        // --chown, --chmod, --link: no effect on what is read.
                    } else {
                        toks.push(t.to_string());
                    }
                }
                assert!(
                    toks.len() >= 2 && !toks[0].starts_with('['),
                    "Dockerfile: COPY {rest}: use `COPY SRC... DEST`"
                );
                let dest = toks.pop().expect("two tokens");
                match from {
                    Some(f) => s.copies_from_stages.push(f),
                    None => s.copies.push((toks, dest, s.workdir.clone())),
                }
            }
            "RUN" => s.runs.push(rest.to_string()),
            "EXPOSE" => s.expose.extend(rest.split_whitespace().map(|p| {
                p.trim_end_matches("/tcp")
                    .parse::<u16>()
                    .unwrap_or_else(|e| panic!("Dockerfile: EXPOSE {p}: {e}"))
            })),
            "USER" => s.user = Some(rest.trim().to_string()),
            "CMD" => s.cmd = Some(exec_form(rest, "CMD")),
            "ENTRYPOINT" => s.entrypoint = Some(exec_form(rest, "ENTRYPOINT")),
            "HEALTHCHECK" => {
                let at = rest
                    .find(" CMD ")
                    .map(|i| i + 1)
                    .or_else(|| rest.starts_with("CMD ").then_some(0))
                    .unwrap_or_else(|| panic!("Dockerfile: HEALTHCHECK {rest}: no CMD"));
                s.healthcheck = Some(exec_form(&rest[at + 4..], "HEALTHCHECK CMD"));
            }
            _ => {}
        }
    }
    assert!(stages.len() >= 2, "the Dockerfile must be multi-stage");
    stages
}

fn dockerfile() -> Vec<Stage> {
    parse_dockerfile(&read("Dockerfile"))
}

/// The runtime stage's main command: ENTRYPOINT + CMD, except that the image's own wrapper
/// ENTRYPOINT (which `exec`s its arguments; see `the_entrypoint_*`) is left out, so what is
/// checked against the binaries is the command it runs.
fn main_command(run: &Stage) -> Vec<String> {
    let mut main = match &run.entrypoint {
        Some(e) if e.len() == 1 && e[0] == ENTRYPOINT => Vec::new(),
        Some(e) => e.clone(),
        None => Vec::new(),
    };
    main.extend(run.cmd.clone().unwrap_or_default());
    main
}

// ---------------------------------------------------------------------------------------------
// .dockerignore (moby's rules: paths relative to the context, `*` `?` within a segment, `**`
// any number of segments, `!` re-includes, the last matching pattern wins, and a pattern that
// matches a folder excludes everything in it).

struct Ignore(Vec<(bool, Vec<String>)>);

fn glob_segment(p: &[u8], s: &[u8]) -> bool {
    match (p.first(), s.first()) {
        (None, None) => true,
        (Some(b'*'), _) => glob_segment(&p[1..], s) || (!s.is_empty() && glob_segment(p, &s[1..])),
        (Some(b'?'), Some(_)) => glob_segment(&p[1..], &s[1..]),
        (Some(a), Some(b)) if a == b => glob_segment(&p[1..], &s[1..]),
        _ => false,
    }
}

fn glob_path(p: &[String], s: &[&str]) -> bool {
    match p.first() {
        None => s.is_empty(),
        Some(x) if x == "**" => glob_path(&p[1..], s) || (!s.is_empty() && glob_path(p, &s[1..])),
        Some(x) => {
            !s.is_empty()
                && glob_segment(x.as_bytes(), s[0].as_bytes())
                && glob_path(&p[1..], &s[1..])
        }
    }
}

impl Ignore {
    fn parse(text: &str) -> Ignore {
        Ignore(
            text.lines()
                .map(str::trim)
                .filter(|l| !l.is_empty() && !l.starts_with('#'))
                .map(|l| {
                    let (neg, p) = match l.strip_prefix('!') {
                        Some(p) => (true, p.trim()),
                        None => (false, l),
                    };
                    let segs = p
                        .trim_start_matches('/')
                        .split('/')
                        .filter(|s| !s.is_empty() && *s != ".")
                        .map(String::from)
                        .collect();
                    (neg, segs)
                })
                .collect(),
        )
    }
    fn excluded(&self, rel: &str) -> bool {
        let segs: Vec<&str> = rel
            .split('/')
            .filter(|s| !s.is_empty() && *s != ".")
            .collect();
        let mut out = false;
        for (neg, pat) in &self.0 {
            if (1..=segs.len()).any(|k| glob_path(pat, &segs[..k])) {
                out = !neg;
            }
        }
        out
    }
}

/// Every file under `dir` (relative to the workspace), skipping any `target` folder.
fn files_under(rel: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![rel.trim_end_matches('/').to_string()];
    while let Some(d) = stack.pop() {
        let p = workspace().join(&d);
        if p.is_file() {
            out.push(d);
            continue;
        }
        for e in std::fs::read_dir(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())) {
            let e = e.expect("dir entry");
            let name = e.file_name().to_string_lossy().into_owned();
            if name == "target" {
                continue;
            }
            stack.push(format!("{d}/{name}"));
        }
    }
    out
}

/// The workspace members listed in the root Cargo.toml.
fn workspace_members() -> Vec<String> {
    let text = read("Cargo.toml");
    let start = text.find("members").expect("Cargo.toml lists members");
    let open = start + text[start..].find('[').expect("members = [");
    let close = open + text[open..].find(']').expect("members = [...]");
    text[open + 1..close]
        .split(',')
        .map(|m| m.trim().trim_matches('"').to_string())
        .filter(|m| !m.is_empty())
        .collect()
}

// ---------------------------------------------------------------------------------------------
// The compose file, read into what the checks need

struct Service {
    name: String,
    argv: Vec<String>,
    health: Option<Vec<String>>,
    health_disabled: bool,
    ports: Vec<(u16, u16)>,
    volumes: Vec<(String, String)>,
    depends_healthy: Vec<String>,
    build: Option<String>,
    image: Option<String>,
    user: Option<String>,
}

/// docker-compose.yml as far as these checks read it (a YAML crate reads the file).
#[derive(serde::Deserialize)]
struct ComposeFile {
    services: BTreeMap<String, ComposeService>,
}

#[derive(serde::Deserialize)]
struct ComposeService {
    command: Option<serde_yaml_ng::Value>,
    healthcheck: Option<Healthcheck>,
    #[serde(default)]
    ports: Vec<String>,
    #[serde(default)]
    volumes: Vec<String>,
    depends_on: Option<serde_yaml_ng::Value>,
    build: Option<String>,
    image: Option<String>,
    user: Option<String>,
}

#[derive(serde::Deserialize)]
struct Healthcheck {
    test: Option<Vec<String>>,
    #[serde(default)]
    disable: bool,
}

fn compose() -> Vec<Service> {
    let file: ComposeFile = serde_yaml_ng::from_str(&read("docker-compose.yml"))
        .unwrap_or_else(|e| panic!("docker-compose.yml: {e}"));
    file.services
        .into_iter()
        .map(|(name, s)| service(name, s))
        .collect()
}

/// One compose service, checked for the forms these tests need (exec-form commands, `CMD`
/// health tests, long-form `depends_on`).
fn service(name: String, s: ComposeService) -> Service {
    let argv: Vec<String> = match s.command {
        Some(c @ serde_yaml_ng::Value::Sequence(_)) => {
            serde_yaml_ng::from_value(c).unwrap_or_else(|e| panic!("service {name}: command: {e}"))
        }
        Some(other) => panic!(
            "service {name}: command must be an exec-form list so it can be checked, got {other:?}"
        ),
        None => panic!("service {name}: no command (the image's CMD is the planner's)"),
    };
    let health_disabled = s.healthcheck.as_ref().is_some_and(|h| h.disable);
    let health = s.healthcheck.and_then(|h| h.test).map(|v| {
        assert_eq!(
            v.first().map(String::as_str),
            Some("CMD"),
            "service {name}: healthcheck.test must be [\"CMD\", ...] so it can be checked"
        );
        v[1..].to_vec()
    });
    let port = |p: &String| {
        // [IP:]HOST:CONTAINER
        let (h, c) = p
            .rsplit_once(':')
            .map(|(ip_h, c)| (ip_h.rsplit(':').next().unwrap_or(ip_h), c))
            .unwrap_or_else(|| panic!("service {name}: port {p} must be [IP:]HOST:CONTAINER"));
        let num = |x: &str| {
            x.trim_end_matches("/tcp")
                .parse::<u16>()
                .unwrap_or_else(|e| panic!("service {name}: port {p}: {e}"))
        };
        (num(h), num(c))
    };
    let volume = |v: &String| {
        let (host, container) = v
            .split_once(':')
            .unwrap_or_else(|| panic!("service {name}: volume {v} must be HOST:CONTAINER"));
        let container = container.split(':').next().unwrap_or(container);
        (host.to_string(), container.to_string())
    };
    let depends_healthy = match s.depends_on {
        None => Vec::new(),
        Some(serde_yaml_ng::Value::Mapping(m)) => m
            .iter()
            .filter(|(_, c)| c.get("condition").and_then(|c| c.as_str()) == Some("service_healthy"))
            .filter_map(|(k, _)| k.as_str().map(String::from))
            .collect(),
        Some(_) => panic!("service {name}: depends_on must be the long form with conditions"),
    };
    Service {
        argv,
        health,
        health_disabled,
        ports: s.ports.iter().map(port).collect(),
        volumes: s.volumes.iter().map(volume).collect(),
        depends_healthy,
        build: s.build,
        image: s.image,
        user: s.user,
        name,
    }
}

/// The value of `--flag VALUE` or `--flag=VALUE` in an argument list.
fn flag<'a>(argv: &'a [String], name: &str) -> Option<&'a str> {
    argv.iter().enumerate().find_map(|(i, a)| {
        if a == name {
            argv.get(i + 1).map(String::as_str)
        } else {
            a.strip_prefix(name).and_then(|r| r.strip_prefix('='))
        }
    })
}

/// `HOST:PORT` or `http://HOST:PORT` → (host, port).
fn host_port(addr: &str) -> (String, u16) {
    let a = addr
        .strip_prefix("http://")
        .or_else(|| addr.strip_prefix("https://"))
        .unwrap_or(addr)
        .trim_end_matches('/');
    let (h, p) = a
        .rsplit_once(':')
        .unwrap_or_else(|| panic!("{addr}: no port"));
    (
        h.to_string(),
        p.parse().unwrap_or_else(|e| panic!("{addr}: {e}")),
    )
}

/// The port a server command listens on.
fn listen_port(argv: &[String]) -> Option<u16> {
    flag(argv, "--listen").map(|l| host_port(l).1)
}

// ---------------------------------------------------------------------------------------------
// The checks

#[test]
fn every_command_line_is_accepted_by_its_binary() {
    let mut problems = Vec::new();
    let mut checked = 0;
    for s in compose() {
        for argv in std::iter::once(&s.argv).chain(s.health.as_ref()) {
            checked += 1;
            if let Err(e) = check_argv(argv) {
                problems.push(format!("docker-compose.yml service {}: {e}", s.name));
            }
        }
    }
    let stages = dockerfile();
    let run = stages.last().expect("a stage");
    let main = main_command(run);
    assert!(
        !main.is_empty(),
        "the runtime stage has no CMD / ENTRYPOINT"
    );
    for (what, argv) in [
        ("CMD/ENTRYPOINT", Some(main)),
        ("HEALTHCHECK", run.healthcheck.clone()),
    ] {
        let argv = argv.unwrap_or_else(|| panic!("the runtime stage has no {what}"));
        checked += 1;
        if let Err(e) = check_argv(&argv) {
            problems.push(format!("Dockerfile {what}: {e}"));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    assert!(checked >= 7, "only {checked} command lines found");
}

#[test]
fn health_checks_use_the_probe_of_the_binary_they_watch() {
    let stages = dockerfile();
    let run = stages.last().expect("a stage");
    let main = main_command(run);
    let image_health = run.healthcheck.clone().expect("Dockerfile HEALTHCHECK");
    let check = |who: &str, server: &[String], probe: &[String]| {
        assert_eq!(
            probe.first(),
            server.first(),
            "{who}: the health probe must be the served binary's own (each checks its own service name)"
        );
        assert_eq!(
            probe.get(1).map(String::as_str),
            Some("probe"),
            "{who}: {probe:?} is not a probe"
        );
        let (host, port) = host_port(
            flag(probe, "--addr").unwrap_or_else(|| panic!("{who}: probe without --addr")),
        );
        assert!(
            host == "127.0.0.1" || host == "localhost",
            "{who}: a healthcheck runs inside the container: probe 127.0.0.1, not {host}"
        );
        assert_eq!(
            Some(port),
            listen_port(server),
            "{who}: the probe's port is not the one {server:?} listens on"
        );
    };
    check("Dockerfile", &main, &image_health);
    for s in compose() {
        match (&s.health, s.health_disabled) {
            (Some(h), _) => check(&format!("service {}", s.name), &s.argv, h),
            (None, true) => {}
            // Inherits the image's HEALTHCHECK: only right if it serves what that probes.
            (None, false) => check(
                &format!("service {} (image HEALTHCHECK)", s.name),
                &s.argv,
                &image_health,
            ),
        }
    }
}

#[test]
fn ports_and_service_names_agree() {
    let services = compose();
    let by_name: BTreeMap<&str, &Service> = services.iter().map(|s| (s.name.as_str(), s)).collect();
    for name in ["planner", "sim", "demo"] {
        assert!(
            by_name.contains_key(name),
            "docker-compose.yml has no service {name}"
        );
    }
    let stages = dockerfile();
    let run = stages.last().expect("a stage");

    // The servers: listening beyond loopback, on a published port the image EXPOSEs.
    for (name, bin, port) in [
        ("planner", "taskspace-planner", 50051),
        ("sim", "taskspace-sim", 50052),
    ] {
        let s = by_name[name];
        assert_eq!(
            s.argv.first().map(String::as_str),
            Some(bin),
            "service {name} runs {bin}"
        );
        let listen =
            flag(&s.argv, "--listen").unwrap_or_else(|| panic!("service {name}: no --listen"));
        let (host, p) = host_port(listen);
        assert_eq!(
            host, "0.0.0.0",
            "service {name}: a container must listen on 0.0.0.0, not {host}"
        );
        assert_eq!(
            p, port,
            "service {name}: the README and scripts use port {port}"
        );
        assert!(
            s.ports.contains(&(port, port)),
            "service {name}: port {port} is not published as {port}:{port} (ports {:?})",
            s.ports
        );
        assert!(
            run.expose.contains(&port),
            "Dockerfile EXPOSE {:?} lacks {port}",
            run.expose
        );
    }
    // The image's default command serves the planner on its exposed port.
    let main = main_command(run);
    let p = listen_port(&main).expect("the default CMD listens");
    assert!(
        run.expose.contains(&p),
        "CMD listens on {p}, EXPOSE {:?}",
        run.expose
    );
    assert_eq!(
        host_port(flag(&main, "--listen").expect("--listen")).0,
        "0.0.0.0"
    );

    // The demo: reaches each server by its service name and listen port, after both are healthy.
    let demo = by_name["demo"];
    assert_eq!(
        demo.argv.get(..2),
        Some(&["taskspace".to_string(), "run".to_string()][..])
    );
    for (url_flag, bin) in [
        ("--planner", "taskspace-planner"),
        ("--sim", "taskspace-sim"),
    ] {
        let url = flag(&demo.argv, url_flag).unwrap_or_else(|| panic!("demo: no {url_flag}"));
        let (host, port) = host_port(url);
        let target = by_name
            .get(host.as_str())
            .unwrap_or_else(|| panic!("demo {url_flag} {url}: `{host}` is not a compose service"));
        assert_eq!(
            target.argv.first().map(String::as_str),
            Some(bin),
            "demo {url_flag} {url}: {host} does not run {bin}"
        );
        assert_eq!(
            Some(port),
            listen_port(&target.argv),
            "demo {url_flag} {url}: {host} listens elsewhere"
        );
        assert!(
            demo.depends_healthy.contains(&host),
            "demo must wait for {host} with condition: service_healthy (has {:?})",
            demo.depends_healthy
        );
        assert!(
            target.health.is_some() || !target.health_disabled,
            "{host} has no healthcheck to wait for"
        );
    }
    // Its report goes to a mounted ./out.
    let report = flag(&demo.argv, "--report").expect("demo --report");
    let mount = demo
        .volumes
        .iter()
        .find(|(_, c)| c == report)
        .unwrap_or_else(|| {
            panic!(
                "demo --report {report} is not a mounted volume ({:?})",
                demo.volumes
            )
        });
    assert_eq!(
        mount.0.trim_end_matches('/'),
        "./out",
        "the report lands in ./out"
    );
    // The scenario it runs is in the image, relative to the runtime WORKDIR.
    let scenario = demo.argv.get(2).expect("demo scenario");
    assert!(
        workspace().join(scenario).is_file(),
        "{scenario} does not exist"
    );
    let in_image = format!("{}/{scenario}", run.workdir.trim_end_matches('/'));
    let copied = run.copies.iter().any(|(srcs, dest, wd)| {
        let dest = if dest.starts_with('/') {
            dest.clone()
        } else {
            format!("{}/{dest}", wd.trim_end_matches('/'))
        };
        srcs.iter().any(|src| {
            let rel = scenario.strip_prefix(&format!("{}/", src.trim_end_matches('/')));
            rel.is_some_and(|r| in_image == format!("{}/{r}", dest.trim_end_matches('/')))
        })
    });
    assert!(
        copied,
        "the runtime stage does not COPY {scenario} to {in_image}"
    );

    // One image for all, built rather than pulled.
    for s in &services {
        assert_eq!(
            s.build.as_deref(),
            Some("."),
            "service {}: build: . (else compose tries to pull {:?})",
            s.name,
            s.image
        );
        assert_eq!(
            s.image, services[0].image,
            "service {}: one image for all services",
            s.name
        );
    }
}

#[test]
fn dockerfile_builds_in_rust_runs_slim_as_non_root() {
    let stages = dockerfile();
    let (build, run) = (&stages[0], stages.last().expect("a stage"));
    // The build image is an official Rust image new enough for the workspace.
    let (image, tag) = build.from.split_once(':').expect("a tagged build image");
    assert_eq!(image, "rust", "build in the official rust image");
    let want_minor: u32 = read("Cargo.toml")
        .lines()
        .find_map(|l| l.strip_prefix("rust-version = \"1."))
        .and_then(|r| r.split(['.', '"']).next())
        .and_then(|m| m.parse().ok())
        .expect("workspace rust-version = \"1.N\"");
    if let Some(minor) = tag.strip_prefix("1.") {
        let minor: u32 = minor
            .split(['.', '-'])
            .next()
            .and_then(|m| m.parse().ok())
            .expect("rust:1.N");
        assert!(
            minor >= want_minor,
            "rust:{tag} is older than the workspace's rust 1.{want_minor}"
        );
    } else {
        assert!(
            tag == "1" || tag.starts_with("1-") || tag == "latest" || tag.starts_with("bookworm"),
            "rust:{tag}?"
        );
    }
    // It builds every binary that the image's commands and the compose file run.
    let cargo = build
        .runs
        .iter()
        .find(|r| r.contains("cargo build"))
        .expect("a cargo build RUN");
    assert!(cargo.contains("--release"), "build in release: {cargo}");
    for b in BINARIES {
        assert!(
            cargo.contains(&format!("--bin {b} ")) || cargo.ends_with(&format!("--bin {b}")),
            "the build does not build {b}"
        );
    }
    // The runtime is slim Debian, takes only the binaries from the build, runs as non-root.
    assert!(
        run.from.starts_with("debian:") && run.from.ends_with("-slim"),
        "runtime image {}",
        run.from
    );
    assert_eq!(
        run.copies_from_stages,
        vec![build.name.clone().expect("named build stage")]
    );
    for r in &run.runs {
        for tool in [
            "apt-get install",
            "cargo",
            "rustc",
            "gcc",
            "build-essential",
        ] {
            assert!(
                !r.contains(tool),
                "the runtime stage installs or runs build tools: {r}"
            );
        }
    }
    let user = run.user.as_deref().expect("USER in the runtime stage");
    let who = user.split(':').next().unwrap_or(user);
    assert!(who != "root" && who != "0", "the runtime runs as root");
}

#[test]
fn build_context_has_what_the_dockerfile_copies() {
    let ignore = Ignore::parse(&read(".dockerignore"));
    let stages = dockerfile();
    let mut covered: Vec<String> = Vec::new();
    for s in &stages {
        for (srcs, dest, _) in &s.copies {
            for src in srcs {
                assert!(
                    !src.contains(['*', '?']),
                    "COPY {src}: globs are not checked here"
                );
                let rel = src.trim_start_matches("./").trim_end_matches('/');
                let p = workspace().join(rel);
                assert!(
                    p.exists(),
                    "COPY {src} {dest}: {} does not exist",
                    p.display()
                );
                assert!(
                    !ignore.excluded(rel),
                    "COPY {src}: .dockerignore excludes it"
                );
                let files = files_under(rel);
                let kept = files.iter().filter(|f| !ignore.excluded(f)).count();
                assert!(
                    kept > 0,
                    "COPY {src}: .dockerignore excludes everything in it"
                );
                covered.push(rel.to_string());
            }
        }
    }
    // cargo needs every member's manifest and sources, and the lock file for --locked.
    let needed = |f: &str| {
        f.ends_with(".rs")
            || f.ends_with("Cargo.toml")
            || f.ends_with(".proto")
            || f == "Cargo.lock"
    };
    let mut wanted: Vec<String> = vec!["Cargo.toml".into(), "Cargo.lock".into()];
    for m in workspace_members() {
        wanted.extend(files_under(&m).into_iter().filter(|f| needed(f)));
    }
    for f in wanted {
        let in_copy = covered
            .iter()
            .any(|c| f == *c || f.starts_with(&format!("{c}/")));
        assert!(
            in_copy,
            "{f} is needed by cargo but no COPY brings it into the build stage"
        );
        assert!(
            !ignore.excluded(&f),
            "{f} is needed by cargo but .dockerignore excludes it"
        );
    }
}

#[test]
fn dockerignore_keeps_build_output_and_vcs_out() {
    let ignore = Ignore::parse(&read(".dockerignore"));
    for p in [
        "target",
        "target/debug/taskspace",
        "target/release/taskspace-planner",
        "server/target/x",
        "out/index.html",
        ".git",
        ".git/HEAD",
    ] {
        assert!(ignore.excluded(p), ".dockerignore does not exclude {p}");
    }
    for p in [
        "Cargo.toml",
        "Cargo.lock",
        "scenarios/clean.json",
        "proto/taskspace/v1",
        "server/src/main.rs",
    ] {
        assert!(!ignore.excluded(p), ".dockerignore excludes {p}");
    }
}

/// Shell words of `line` (quotes removed), `$VAR` / `${VAR}` expanded from `vars`.
fn shell_words(line: &str, vars: &BTreeMap<String, String>) -> Vec<String> {
    let mut words = Vec::new();
    let mut cur = String::new();
    let (mut sq, mut dq, mut any) = (false, false, false);
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\'' if !dq => {
                sq = !sq;
                any = true;
            }
            '"' if !sq => {
                dq = !dq;
                any = true;
            }
            '$' if !sq => {
                let braced = chars.peek() == Some(&'{');
                if braced {
                    chars.next();
                }
                let mut name = String::new();
                while let Some(&n) = chars.peek() {
                    if n.is_ascii_alphanumeric() || n == '_' {
                        name.push(n);
                        chars.next();
                    } else {
                        break;
                    }
                }
                if braced {
                    for n in chars.by_ref() {
                        if n == '}' {
                            break;
                        }
                    }
                }
                match vars.get(&name) {
                    Some(v) => cur.push_str(v),
                    None => {
                        cur.push('$');
                        cur.push_str(&name);
                    }
                }
            }
            c if c.is_whitespace() && !sq && !dq => {
                if !cur.is_empty() || any {
                    words.push(std::mem::take(&mut cur));
                }
                any = false;
            }
            c => cur.push(c),
        }
    }
    if !cur.is_empty() || any {
        words.push(cur);
    }
    words
}

#[test]
fn compose_local_script_runs_what_compose_runs() {
    let text = read("scripts/compose-local.sh");
    // Defaults of VAR="${VAR:-default}".
    let mut vars = BTreeMap::new();
    for l in text.lines() {
        if let Some((name, rest)) = l.split_once("=\"${")
            && let Some(default) = rest
                .strip_prefix(&format!("{name}:-"))
                .and_then(|r| r.strip_suffix("}\""))
        {
            vars.insert(name.to_string(), default.to_string());
        }
    }
    vars.insert("BIN".into(), "@BIN".into());
    // Invocations of the binaries: `"$BIN/NAME" ARGS...` up to a redirection or `&`.
    let joined = text.replace("\\\n", " ");
    let mut invocations: Vec<Vec<String>> = Vec::new();
    for line in joined
        .lines()
        .map(str::trim)
        .filter(|l| !l.starts_with('#') && !l.starts_with("echo"))
    {
        let words = shell_words(line, &vars);
        if let Some(at) = words.iter().position(|w| w.starts_with("@BIN/")) {
            let argv: Vec<String> = std::iter::once(words[at]["@BIN/".len()..].to_string())
                .chain(
                    words[at + 1..]
                        .iter()
                        .take_while(|w| {
                            !w.starts_with(['>', '&', '|', ';', ')']) && !w.starts_with("2>")
                        })
                        .cloned(),
                )
                .collect();
            invocations.push(argv);
        }
    }
    // What compose runs, with the container network mapped onto loopback.
    let services = compose();
    let names: Vec<&str> = services.iter().map(|s| s.name.as_str()).collect();
    let demo_out = services
        .iter()
        .flat_map(|s| s.volumes.iter())
        .map(|(h, c)| (c.clone(), h.trim_start_matches("./").to_string()))
        .collect::<Vec<_>>();
    let local = |argv: &[String]| -> Vec<String> {
        argv.iter()
            .map(|a| {
                let mut a = a.replace("0.0.0.0:", "127.0.0.1:");
                for n in &names {
                    a = a.replace(&format!("://{n}:"), "://127.0.0.1:");
                }
                for (c, h) in &demo_out {
                    if a == *c {
                        a = h.clone();
                    }
                }
                a
            })
            .collect()
    };
    let mut missing = Vec::new();
    for s in &services {
        for argv in std::iter::once(&s.argv).chain(s.health.as_ref()) {
            let want = local(argv);
            if !invocations.contains(&want) {
                missing.push(format!("service {}: {want:?}", s.name));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "scripts/compose-local.sh does not run (with its default ports):\n{}\nit runs:\n{invocations:#?}",
        missing.join("\n")
    );
    assert!(
        text.contains("trap"),
        "the script must stop the servers on exit (trap)"
    );
}

/// `${VAR:-default}` → `default` (what compose substitutes when VAR is unset); other text kept.
fn compose_defaults(s: &str) -> String {
    let mut out = String::new();
    let mut rest = s;
    while let Some(at) = rest.find("${") {
        out.push_str(&rest[..at]);
        let Some(end) = rest[at..].find('}') else {
            out.push_str(&rest[at..]);
            return out;
        };
        let inner = &rest[at + 2..at + end];
        out.push_str(inner.split_once(":-").map_or("", |(_, d)| d));
        rest = &rest[at + end + 1..];
    }
    out.push_str(rest);
    out
}

#[test]
fn the_entrypoint_is_the_shipped_script_and_the_demo_starts_as_root() {
    let stages = dockerfile();
    let run = stages.last().expect("a stage");
    assert_eq!(
        run.entrypoint.as_deref(),
        Some(&[ENTRYPOINT.to_string()][..]),
        "the runtime stage's ENTRYPOINT must be [\"{ENTRYPOINT}\"] ({ENTRYPOINT_SRC})"
    );
    let installed_at = format!("/usr/local/bin/{ENTRYPOINT}");
    let installed = run.copies.iter().any(|(srcs, dest, wd)| {
        let dest = if dest.starts_with('/') {
            dest.clone()
        } else {
            format!("{}/{dest}", wd.trim_end_matches('/'))
        };
        srcs.iter()
            .any(|s| s.trim_start_matches("./") == ENTRYPOINT_SRC)
            && dest == installed_at
    });
    assert!(
        installed,
        "the runtime stage must COPY {ENTRYPOINT_SRC} to {installed_at}"
    );
    let script = read(ENTRYPOINT_SRC);
    assert!(
        script.starts_with("#!/bin/sh\n"),
        "{ENTRYPOINT_SRC}: a POSIX sh script (the slim image has no bash guarantee)"
    );
    assert!(
        script.contains("exec \"$@\"") && script.contains("exec $as_owner \"$@\""),
        "{ENTRYPOINT_SRC} must exec its command, so that the command is PID 1 and gets SIGTERM"
    );
    // The folder whose owner it runs as is where compose mounts ./out for the demo's report.
    assert!(
        script.contains("${TASKSPACE_OUT:-/out}"),
        "{ENTRYPOINT_SRC}: the report folder defaults to /out"
    );
    let services = compose();
    let demo = services
        .iter()
        .find(|s| s.name == "demo")
        .expect("a demo service");
    assert_eq!(
        flag(&demo.argv, "--report"),
        Some("/out"),
        "the demo writes to /out, the folder the entrypoint takes the owner of"
    );
    let user = demo.user.as_deref().map(compose_defaults);
    assert!(
        matches!(user.as_deref(), Some("0:0" | "0" | "root" | "root:root")),
        "demo user {:?} (unset: {user:?}): must default to root, so that the entrypoint runs \
         it as the owner of ./out and the report is the caller's",
        demo.user
    );
    for s in services.iter().filter(|s| s.name != "demo") {
        assert!(
            s.user.is_none(),
            "service {}: the servers run as the image's non-root USER",
            s.name
        );
    }
}

/// Runs the entrypoint script with `TASKSPACE_OUT=out`: (exit code, stdout, stderr, its pid).
fn entrypoint(out: &Path, argv: &[&str]) -> (Option<i32>, String, String, u32) {
    let child = Command::new("sh")
        .arg(workspace().join(ENTRYPOINT_SRC))
        .args(argv)
        .env("TASKSPACE_OUT", out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("sh runs");
    let pid = child.id();
    let o = child.wait_with_output().expect("entrypoint ends");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).trim().to_string(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
        pid,
    )
}

#[test]
fn the_entrypoint_runs_the_command_as_the_owner_of_the_report_folder() {
    use std::os::unix::fs::{MetadataExt, PermissionsExt, chown};
    let id = |flag: &str| {
        let o = Command::new("id").arg(flag).output().expect("id runs");
        String::from_utf8_lossy(&o.stdout).trim().to_string()
    };
    let dir = std::env::temp_dir().join(format!("taskspace-entrypoint-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp folder");
    let show = ["sh", "-c", "echo $$ $(id -u) $(id -g) $(id -G)"];

    let (code, _, err, _) = entrypoint(&dir, &[]);
    assert_eq!(code, Some(2), "no command: {err}");

    let me = id("-u");
    let has_setpriv = Command::new("setpriv").arg("--version").output().is_ok();
    if me != "0" || !has_setpriv {
        // Not root (or no util-linux): the command runs as is, as this user.
        let (code, out, err, pid) = entrypoint(&dir, &show);
        assert_eq!(code, Some(0), "{err}");
        let want = format!("{pid} {me} {} ", id("-g"));
        assert!(
            out.starts_with(&want),
            "want `{want}...` (exec'd, same user), got `{out}`"
        );
        eprintln!("(not root or no setpriv: only the non-root path of {ENTRYPOINT_SRC} was run)");
    } else {
        // Root, folder owned by 1000:1000: the command runs as 1000:1000, no other groups,
        // in the same process (exec), and what it writes belongs to 1000:1000.
        chown(&dir, Some(1000), Some(1000)).expect("chown");
        let (code, out, err, pid) = entrypoint(&dir, &show);
        assert_eq!(code, Some(0), "{err}");
        assert_eq!(out, format!("{pid} 1000 1000 1000"), "stderr: {err}");
        let (code, _, err, _) = entrypoint(&dir, &["sh", "-c", "echo x > \"$TASKSPACE_OUT/f\""]);
        assert_eq!(code, Some(0), "{err}");
        let m = std::fs::metadata(dir.join("f")).expect("the command wrote f");
        assert_eq!((m.uid(), m.gid()), (1000, 1000));
        std::fs::remove_file(dir.join("f")).expect("rm f");
        // An owner who cannot write it: refused, with what to do, and the command not run.
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o500)).expect("chmod");
        let (code, out, err, _) = entrypoint(&dir, &show);
        assert_eq!(code, Some(1), "stdout `{out}`, stderr {err}");
        assert!(out.is_empty() && err.contains("chmod u+rwx out"), "{err}");
        // Root's folder: stays root, and says how to get files of your own.
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755)).expect("chmod");
        chown(&dir, Some(0), Some(0)).expect("chown");
        let (code, out, err, pid) = entrypoint(&dir, &show);
        assert_eq!(code, Some(0), "{err}");
        assert!(out.starts_with(&format!("{pid} 0 0")), "{out}");
        assert!(err.contains("mkdir -p out"), "{err}");
    }
    std::fs::remove_dir_all(&dir).expect("rm temp folder");
}

#[test]
fn dockerfile_needs_no_registry_frontend_and_ships_no_debug_info() {
    let text = read("Dockerfile");
    let syntax = text.lines().find(|l| {
        l.strip_prefix('#')
            .map(|r| r.trim_start().to_ascii_lowercase())
            .is_some_and(|r| r.starts_with("syntax") && r[6..].trim_start().starts_with('='))
    });
    assert!(
        syntax.is_none(),
        "Dockerfile: `{}` makes BuildKit pull its frontend from a registry; the built-in one has RUN --mount",
        syntax.unwrap_or_default()
    );
    let stages = dockerfile();
    let cargo = stages[0]
        .runs
        .iter()
        .find(|r| r.contains("cargo build"))
        .expect("a cargo build RUN");
    assert!(
        [
            "CARGO_PROFILE_RELEASE_DEBUG=false",
            "CARGO_PROFILE_RELEASE_STRIP=debuginfo",
            "CARGO_PROFILE_RELEASE_STRIP=symbols",
            "strip --strip-debug",
        ]
        .iter()
        .any(|x| cargo.contains(x)),
        "the image's binaries must not carry debug info (most of their size): {cargo}"
    );
    let run = stages.last().expect("a stage");
    for r in run
        .runs
        .iter()
        .filter(|r| r.contains("useradd") || r.contains("groupadd"))
    {
        assert!(
            !r.contains("--system") && !r.split_whitespace().any(|w| w == "-r"),
            "a --system account with a uid above SYS_UID_MAX makes useradd warn: {r}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// The checkers themselves can fail.

#[test]
fn check_argv_refuses_what_the_binaries_do_not_have() {
    let v = |s: &str| s.split_whitespace().map(String::from).collect::<Vec<_>>();
    assert!(check_argv(&v("taskspace-planner --listen 0.0.0.0:50051")).is_ok());
    assert!(check_argv(&v("taskspace-sim serve --listen 0.0.0.0:50052")).is_ok());
    assert!(
        check_argv(&v(
            "taskspace run scenarios/clean.json --planner http://p:1 --report /out"
        ))
        .is_ok()
    );
    for bad in [
        "taskspace-planner --lsten 0.0.0.0:50051",
        "taskspace-planner serve --listen 0.0.0.0:50051",
        "taskspace-sim probe --listen 127.0.0.1:50052",
        "taskspace-sim --listen",
        "taskspace run",
        "taskspace run a.json b.json",
        "taskspace run a.json --server http://x:1",
        "grpcurl -plaintext localhost:50051 list",
    ] {
        assert!(check_argv(&v(bad)).is_err(), "accepted: {bad}");
    }
}

#[test]
fn the_dockerignore_matcher_follows_the_rules() {
    let i = Ignore::parse("target\n**/*.tmp\nout/*\n!out/keep\n/data\n");
    assert!(i.excluded("target/x/y"));
    assert!(
        !i.excluded("sim/target"),
        "`target` matches at the top only"
    );
    assert!(i.excluded("a/b/c.tmp") && i.excluded("c.tmp"));
    assert!(i.excluded("out/x") && !i.excluded("out/keep"));
    assert!(i.excluded("data/mit-push/README.md"));
    assert!(!i.excluded("scenarios/clean.json"));
}
