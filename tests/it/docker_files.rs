//! What can be checked about the container files without a Docker engine (the Dockerfile is
//! read with a BuildKit-compatible parser, the compose file with a YAML crate):
//! - every command line of `docker-compose.yml` (commands, healthcheck tests) and of the
//!   Dockerfile (CMD, HEALTHCHECK, ENTRYPOINT) is accepted by its binary's own clap definition
//!   (`Cli::try_parse_from`, exported from each binary's library);
//! - ports and service names agree between the compose file, the Dockerfile's EXPOSE, the
//!   listen addresses, the health probes and the demo's URLs;
//! - every path the Dockerfile COPYs is in the build context and not excluded by
//!   `.dockerignore`; every workspace member's sources reach the build; `target/` stays out;
//! - every file a workspace crate reads at compile time (`include_str!`, `include_bytes!`,
//!   `include!`, a path its build script names) is COPYed into a build stage, not only into
//!   the runtime, and not excluded by `.dockerignore`;
//! - `scripts/compose-local.sh` runs the compose file's commands, on loopback addresses;
//! - the image's ENTRYPOINT, `docker/entrypoint.sh`, `exec`s its command: as given when started
//!   as non-root, as the owner of the report folder when started as root (run here: as root,
//!   both paths for real with `setpriv`; else the non-root path only); the demo starts as root;
//! - the Dockerfile has no `# syntax=` line, strips debug info, adds its user without `--system`;
//! - the swarm stack and Kubernetes manifests under `deploy/` (module `deploy`, docker_files/deploy.rs).

mod deploy;

use globset::{GlobBuilder, GlobMatcher};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

const BINARIES: [&str; 3] = ["taskspace", "taskspace-planner", "taskspace-sim"];
/// The servers: compose service, binary, port (the README's and the scripts'), the demo's flag.
const SERVERS: [(&str, &str, u16, &str); 2] = [
    ("planner", "taskspace-planner", 50051, "--planner"),
    ("sim", "taskspace-sim", 50052, "--sim"),
];
/// The image's ENTRYPOINT, on PATH in the image, and the script it is copied from.
const ENTRYPOINT: &str = "taskspace-entrypoint";
const ENTRYPOINT_SRC: &str = "docker/entrypoint.sh";
/// The workspace: the build context, and where the paths below are relative to.
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

fn read(rel: &str) -> String {
    let p = Path::new(ROOT).join(rel);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("reading {}: {e}", p.display()))
}

/// Checks an exec-form command line (`[BIN, ARG...]`) with the binary's own clap definition,
/// exported from its library: what the binary would accept, without building or running it.
fn check_argv(argv: &[String]) -> Result<(), String> {
    use clap::Parser;
    let parsed = match argv.first().ok_or("no command")?.as_str() {
        "taskspace" => taskspace_client::cli::Cli::try_parse_from(argv).map(drop),
        "taskspace-planner" => taskspace_server::cli::Cli::try_parse_from(argv).map(drop),
        "taskspace-sim" => taskspace_sim::cli::Cli::try_parse_from(argv).map(drop),
        bin => return Err(format!("{argv:?}: `{bin}` is not one of {BINARIES:?}")),
    };
    parsed.map_err(|e| format!("{argv:?}: clap refuses it: {e}"))
}

// The Dockerfile ------------------------------------------------------------------------------
#[derive(Default)]
struct Stage {
    from: String,
    name: Option<String>,
    workdir: PathBuf,
    /// COPYs from the build context: (source, destination made absolute).
    copies: Vec<(String, PathBuf)>,
    copies_from_stages: Vec<String>,
    runs: Vec<String>,
    expose: Vec<String>,
    user: Option<String>,
    cmd: Vec<String>,
    entrypoint: Vec<String>,
    healthcheck: Vec<String>,
}

/// The Dockerfile's earlier stages and its runtime (last) stage.
fn dockerfile() -> (Vec<Stage>, Stage) {
    use parse_dockerfile::{Command as C, HealthcheckArguments as H, Instruction as I, Source};
    let text = read("Dockerfile");
    let file = parse_dockerfile::parse(&text).expect("the Dockerfile parses");
    // A `# syntax=` line makes BuildKit pull its frontend from a registry (built-in: RUN --mount).
    let syntax = file.parser_directives.syntax.as_ref();
    assert!(syntax.is_none(), "Dockerfile: a `# syntax=` line");
    let word = |s: &parse_dockerfile::UnescapedString| s.value.to_string();
    // A command as Docker runs it: the exec form as is, the shell form as `/bin/sh -c TEXT`.
    let argv = |c: &C| match c {
        C::Exec(v) => v.value.iter().map(word).collect(),
        C::Shell(s) => vec!["/bin/sh".into(), "-c".into(), s.value.replace("\\\n", " ")],
        other => panic!("Dockerfile: {other:?}"),
    };
    let path = |p: &Source| match p {
        Source::Path(p) => word(p),
        _ => panic!("Dockerfile: COPY of a here-document"),
    };
    // `FROM name-${ARG}` as the default build sees it: the global ARGs' defaults put in.
    let defaults = file.global_args().map(|a| a.arguments.value.to_string());
    let defaults: Vec<(String, String)> = defaults
        .filter_map(|a| {
            a.split_once('=')
                .map(|(k, v)| (format!("${{{k}}}"), v.to_string()))
        })
        .collect();
    let from = |image: String| {
        let put = |image: String, (k, v): &(String, String)| image.replace(k, v);
        defaults.iter().fold(image, put)
    };
    let mut stages: Vec<Stage> = Vec::new();
    for st in file.stages() {
        let mut s = Stage {
            from: from(word(&st.from.image)),
            name: st.from.as_.as_ref().map(|(_, n)| word(n)),
            workdir: "/".into(),
            ..Stage::default()
        };
        for i in st.instructions {
            match i {
                I::Workdir(w) => s.workdir = s.workdir.join(word(&w.arguments)),
                I::Add(_) => panic!("Dockerfile: use COPY, not ADD"),
                I::Copy(c) => {
                    let dest = s.workdir.join(word(&c.dest));
                    let src = c.src.iter().map(|p| (path(p), dest.clone()));
                    match c.options.iter().find(|f| f.name.value == "from") {
                        Some(f) => s.copies_from_stages.extend(f.value.as_ref().map(word)),
                        None => s.copies.extend(src),
                    }
                }
                I::Run(r) => s.runs.push(argv(&r.arguments).join(" ")),
                I::Expose(e) => s.expose.extend(e.arguments.iter().map(word)),
                I::User(u) => s.user = Some(word(&u.arguments)),
                I::Cmd(c) => s.cmd = argv(&c.arguments),
                I::Entrypoint(e) => s.entrypoint = argv(&e.arguments),
                I::Healthcheck(h) => match &h.arguments {
                    H::Cmd { arguments, .. } => s.healthcheck = argv(arguments),
                    _ => s.healthcheck.clear(),
                },
                _ => {}
            }
        }
        stages.push(s);
    }
    assert!(stages.len() >= 2, "the Dockerfile must be multi-stage");
    let run = stages.pop().expect("stages");
    (stages, run)
}

/// The stages a default build (no `--build-arg`) runs for the runtime stage: those it copies
/// from and those they are built `FROM`, transitively.
fn default_build(stages: &[Stage], run: &Stage) -> Vec<usize> {
    let named = |n: &String| stages.iter().position(|s| s.name.as_ref() == Some(n));
    let mut todo: Vec<usize> = run.copies_from_stages.iter().filter_map(named).collect();
    let mut used = Vec::new();
    while let Some(i) = todo.pop() {
        if !used.contains(&i) {
            used.push(i);
            let s = &stages[i];
            todo.extend(
                s.copies_from_stages
                    .iter()
                    .chain([&s.from])
                    .filter_map(named),
            );
        }
    }
    used.sort();
    used
}

/// The stage a `FROM stage` chain of empty stages stands for (`binaries` → `build`).
fn resolve<'a>(stages: &'a [Stage], name: &str) -> &'a Stage {
    let s = stages.iter().find(|s| s.name.as_deref() == Some(name));
    let s = s.unwrap_or_else(|| panic!("no stage {name}"));
    let empty = s.copies.is_empty() && s.runs.is_empty() && s.copies_from_stages.is_empty();
    let parent = stages.iter().any(|p| p.name.as_ref() == Some(&s.from));
    if empty && parent {
        resolve(stages, &s.from)
    } else {
        s
    }
}

/// The runtime's ENTRYPOINT + CMD, less the image's own wrapper ENTRYPOINT (which `exec`s its
/// arguments; see `the_entrypoint_*`): the command checked against the binaries.
fn main_command(run: &Stage) -> Vec<String> {
    let wrapper = usize::from(run.entrypoint == [ENTRYPOINT]);
    [&run.entrypoint[wrapper..], &run.cmd].concat()
}

// .dockerignore -------------------------------------------------------------------------------
// moby's rules: paths relative to the context, `*` `?` within a segment, `**` any number of
// segments, `!` re-includes, the last matching pattern wins, and a pattern that matches a folder
// excludes everything in it. globset matches one pattern; the rest is here.
struct Ignore(Vec<(bool, GlobMatcher)>);

/// A path or pattern as moby cleans it: no leading `/`, no `.` or empty segments.
fn clean(p: &str) -> String {
    let segments = p.split('/').filter(|s| !s.is_empty() && *s != ".");
    segments.collect::<Vec<_>>().join("/")
}

impl Ignore {
    fn parse(text: &str) -> Ignore {
        let lines = text.lines().map(str::trim);
        let lines = lines.filter(|l| !l.is_empty() && !l.starts_with('#'));
        let pattern = |l: &str| {
            let (neg, p) = l.strip_prefix('!').map_or((false, l), |p| (true, p.trim()));
            let glob = GlobBuilder::new(&clean(p)).literal_separator(true).build();
            (neg, glob.expect(".dockerignore: a glob").compile_matcher())
        };
        Ignore(lines.map(pattern).collect())
    }
    fn excluded(&self, rel: &str) -> bool {
        let path = clean(rel);
        let hit = |m: &GlobMatcher| Path::new(&path).ancestors().any(|a| m.is_match(a));
        let last = self.0.iter().rev().find(|(_, m)| hit(m));
        last.is_some_and(|(neg, _)| !neg)
    }
    /// Asserts what it excludes and keeps (paths separated by spaces).
    fn assert(&self, excluded: &str, kept: &str) {
        for (paths, out) in [(excluded, true), (kept, false)] {
            for p in paths.split_whitespace() {
                assert_eq!(self.excluded(p), out, ".dockerignore excludes {p}?");
            }
        }
    }
}

/// Every file under `rel`, skipping any `target` folder.
fn files_under(rel: &str) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(Path::new(ROOT).join(rel)) else {
        return vec![rel.into()];
    };
    let names = entries.map(|e| e.expect("entry").file_name().to_string_lossy().into_owned());
    let under = |n| files_under(&format!("{rel}/{n}"));
    names.filter(|n| n != "target").flat_map(under).collect()
}

// What the crates read at compile time ---------------------------------------------------------
/// `a/b/../c` as `a/c`: a path relative to the workspace, `..` resolved lexically.
fn normalise(p: &Path) -> String {
    let mut out: Vec<String> = Vec::new();
    for c in p.components() {
        match c.as_os_str().to_string_lossy().as_ref() {
            "." => {}
            ".." => drop(out.pop()),
            s => out.push(s.to_string()),
        }
    }
    out.join("/")
}

/// The literal paths of `include_str!`, `include_bytes!` and `include!` in a source file's
/// code (not its `//` comments, not a string naming the macro), relative to the workspace; `file` is the source's own path.
fn embedded_paths(file: &str, text: &str) -> Vec<String> {
    let dir = Path::new(file).parent().unwrap_or(Path::new(""));
    let code = text.lines().map(|l| l.split("//").next().unwrap_or(""));
    let mut found = Vec::new();
    for line in code {
        for mac in ["include_str!(", "include_bytes!(", "include!("] {
            // Not a macro's name inside a string literal (`"include!("`).
            let calls = line
                .match_indices(mac)
                .filter(|(at, _)| !line[..*at].ends_with('"'));
            for (at, _) in calls {
                let rest = line[at + mac.len()..].trim_start();
                let literal = rest.strip_prefix('"').and_then(|r| r.split('"').next());
                found.extend(literal.map(|l| normalise(&dir.join(l))));
            }
        }
    }
    found
}

/// The string literals of a build script that name a file or folder of the workspace relative
/// to its crate (as `protox::compile(["x.proto"], ["."])` reads them), relative to the workspace.
fn build_script_paths(crate_dir: &str, text: &str) -> Vec<String> {
    let literals = text.split('"').skip(1).step_by(2);
    let rel = literals.filter(|l| !l.is_empty() && *l != "." && !l.contains(['{', '\\', ' ']));
    let paths = rel.map(|l| normalise(&Path::new(crate_dir).join(l)));
    paths.filter(|p| Path::new(ROOT).join(p).exists()).collect()
}

/// Every file the workspace members read at compile time, with the source that reads it.
fn compile_time_reads() -> Vec<(String, String)> {
    let manifest: toml_edit::DocumentMut = read("Cargo.toml").parse().expect("Cargo.toml");
    let members = manifest["workspace"]["members"]
        .as_array()
        .expect("workspace.members");
    let mut reads = Vec::new();
    for member in members
        .iter()
        .map(|m| m.as_str().expect("a path").to_string())
    {
        for f in files_under(&member)
            .into_iter()
            .filter(|f| f.ends_with(".rs"))
        {
            let text = read(&f);
            let paths = if f == format!("{member}/build.rs") {
                build_script_paths(&member, &text)
            } else {
                embedded_paths(&f, &text)
            };
            reads.extend(paths.into_iter().map(|p| (p, f.clone())));
        }
    }
    reads
}

#[test]
fn the_build_stage_has_every_file_the_crates_read_at_compile_time() {
    let ignore = Ignore::parse(&read(".dockerignore"));
    let (stages, run) = dockerfile();
    let used = default_build(&stages, &run);
    let copies = used.iter().flat_map(|&i| &stages[i].copies);
    let sources: Vec<String> = copies.map(|(src, _)| clean(src)).collect();
    let reads = compile_time_reads();
    // The planner's descriptor set and the generator's template, at least, are read.
    let names = |suffix: &str| reads.iter().any(|(p, _)| p.ends_with(suffix));
    assert!(
        names("scenarios/tset6.json") && names(".proto"),
        "reads found: {reads:?}"
    );
    for (path, by) in &reads {
        assert!(
            Path::new(ROOT).join(path).exists(),
            "{by} reads {path}: no such file"
        );
        let copied = sources.iter().any(|c| Path::new(path).starts_with(c));
        assert!(
            copied,
            "{by} reads {path} at compile time: no build stage COPYs it"
        );
        assert!(
            !ignore.excluded(path),
            "{by} reads {path}: .dockerignore excludes it"
        );
    }
}

// The compose file ----------------------------------------------------------------------------
// Read in the forms the checks need (exec-form `command` lists, `["CMD", ...]` health tests,
// long-form `depends_on`): any other form fails to read.
#[derive(serde::Deserialize, Default)]
#[serde(default)]
struct Service {
    command: Vec<String>,
    healthcheck: Healthcheck,
    ports: Vec<String>,
    volumes: Vec<String>,
    depends_on: BTreeMap<String, BTreeMap<String, String>>,
    build: Option<String>,
    image: Option<String>,
    user: Option<String>,
}

#[derive(serde::Deserialize, Default)]
#[serde(default)]
struct Healthcheck {
    test: Option<Vec<String>>,
    disable: bool,
}

fn compose() -> BTreeMap<String, Service> {
    let text = read("docker-compose.yml");
    let file: serde_yaml_ng::Value = serde_yaml_ng::from_str(&text).expect("YAML");
    let services = file["services"].clone();
    serde_yaml_ng::from_value(services).expect("docker-compose.yml services")
}

impl Service {
    /// Its command, then its own health probe (its healthcheck test less the `CMD`) if any.
    fn command_lines(&self) -> Vec<&[String]> {
        let cmd = ["CMD".to_string()];
        let test = self.healthcheck.test.as_deref();
        let probe = test.map(|t| t.strip_prefix(&cmd).expect("test: [\"CMD\", ...]"));
        [&self.command[..]].into_iter().chain(probe).collect()
    }
    /// The host path of the volume mounted at `container`.
    fn mount(&self, container: &str) -> Option<&str> {
        let mut mounts = self.volumes.iter().filter_map(|v| v.split_once(':'));
        let (host, _) = mounts.find(|(_, c)| c.split(':').next() == Some(container))?;
        Some(host.trim_end_matches('/'))
    }
}

/// The value of `--flag VALUE` or `--flag=VALUE` in an argument list, which must have it.
fn flag<'a>(argv: &'a [String], name: &str) -> &'a str {
    let value = |(i, a): (usize, &'a String)| match a.strip_prefix(name)? {
        "" => argv.get(i + 1).map(String::as_str),
        rest => rest.strip_prefix('='),
    };
    let value = argv.iter().enumerate().find_map(value);
    value.unwrap_or_else(|| panic!("{argv:?} has no {name}"))
}

/// `HOST:PORT` or `http://HOST:PORT` → (host, port).
fn host_port(addr: &str) -> (&str, u16) {
    let a = addr.split_once("://").map_or(addr, |(_, a)| a);
    let (h, p) = a.trim_end_matches('/').rsplit_once(':').unwrap_or((a, ""));
    (h, p.parse().unwrap_or_else(|e| panic!("{addr}: {e}")))
}

/// `$VAR`, `${VAR}` and `${VAR:-default}` (the default when VAR is unset) from `vars`, as sh and
/// compose substitute them; unknown variables are kept.
fn expand(s: &str, vars: &BTreeMap<String, String>) -> String {
    shellexpand::env_with_context_no_errors(s, |v| vars.get(v)).into_owned()
}

#[test]
fn every_command_line_is_accepted_by_its_binary() {
    let (_, run) = dockerfile();
    let check = |what: &str, argv: &[String]| check_argv(argv).map_err(|e| format!("{what}: {e}"));
    let mut results = vec![check("Dockerfile CMD/ENTRYPOINT", &main_command(&run))];
    results.push(check("Dockerfile HEALTHCHECK", &run.healthcheck));
    for (name, s) in &compose() {
        let what = format!("docker-compose.yml service {name}");
        results.extend(s.command_lines().into_iter().map(|l| check(&what, l)));
    }
    assert!(results.len() >= 7, "{} command lines only", results.len());
    let errors: Vec<String> = results.into_iter().filter_map(Result::err).collect();
    assert!(errors.is_empty(), "{}", errors.join("\n"));
}

#[test]
fn ports_service_names_and_health_probes_agree() {
    let services = compose();
    let (_, run) = dockerfile();
    let main = main_command(&run);
    let demo = services.get("demo").expect("a demo service");
    let (argv, expose) = (&demo.command, &run.expose);
    assert_eq!(argv[..2], ["taskspace", "run"], "the demo");
    // Each server listens beyond loopback on its port (the README's and the scripts'), published
    // and EXPOSEd; the demo reaches it by its service name and port, once it is healthy.
    for (name, bin, port, url_flag) in SERVERS {
        let s = services.get(name).expect("a server's service");
        let listen = host_port(flag(&s.command, "--listen"));
        let url = host_port(flag(argv, url_flag));
        let got = (s.command.first().map(|b| &b[..]), listen, url);
        let want = (Some(bin), ("0.0.0.0", port), (name, port));
        assert_eq!(got, want, "{name}: (binary, --listen, demo {url_flag})");
        let pair = format!(":{port}:{port}");
        let published = s.ports.iter().any(|p| format!(":{p}").ends_with(&pair));
        assert!(published, "{name}: {:?} lacks {port}:{port}", s.ports);
        assert!(expose.contains(&port.to_string()), "EXPOSE lacks {port}");
        let wait = demo.depends_on.get(name).and_then(|d| d.get("condition"));
        let waits = wait.is_some_and(|c| c == "service_healthy");
        assert!(waits, "the demo must wait for {name}: service_healthy");
        let health = s.healthcheck.test.is_some() || !s.healthcheck.disable;
        assert!(health, "{name}: no healthcheck to wait for");
    }
    // The image's default command serves on 0.0.0.0, on a port it EXPOSEs.
    let (host, port) = host_port(flag(&main, "--listen"));
    let exposed = host == "0.0.0.0" && expose.contains(&port.to_string());
    assert!(exposed, "CMD: {host}:{port}, EXPOSE {expose:?}");
    // Each health probe is the served binary's own (each checks its own service name), at
    // 127.0.0.1 (in the container), on its listen port; no probe: the image's, unless disabled.
    let image = &run.healthcheck[..];
    let mut probes = vec![("Dockerfile".into(), &main, image)];
    for (name, s) in &services {
        let own = s.command_lines().get(1).copied();
        if let Some(p) = own.or((!s.healthcheck.disable).then_some(image)) {
            probes.push((format!("service {name}"), &s.command, p));
        }
        // One image for all, built rather than pulled.
        let built = s.build.as_deref() == Some(".") && s.image == demo.image;
        assert!(built, "{name}: must `build: .` the demo's image");
    }
    for (who, server, probe) in probes {
        let (host, port) = host_port(flag(probe, "--addr"));
        let local = host == "127.0.0.1" || host == "localhost";
        let listen = host_port(flag(server, "--listen")).1;
        let got = (probe.first(), probe.get(1).map(|p| &p[..]), local, port);
        let want = (server.first(), Some("probe"), true, listen);
        assert_eq!(got, want, "{who}: (binary, probe, at 127.0.0.1, port)");
    }
    // The scenario the demo runs is in the image, relative to the runtime WORKDIR.
    let (scenario, in_image) = (&argv[2], run.workdir.join(&argv[2]));
    assert!(Path::new(ROOT).join(scenario).is_file(), "no {scenario}");
    let under = |src: &String| Path::new(scenario).strip_prefix(clean(src)).ok();
    let puts = |(s, dest): &(_, PathBuf)| under(s).is_some_and(|r| dest.join(r) == in_image);
    assert!(run.copies.iter().any(puts), "no COPY to {in_image:?}");
}

/// `--build-arg BINARIES=prebuilt` (CI's container check, `docker/run_compose.sh PREBUILT`): the
/// runtime gets the same three binaries at the same place from `docker/prebuilt/`, which the
/// build context keeps and git ignores; a default build never reads that folder.
#[test]
fn prebuilt_binaries_stand_in_for_the_build_stage_only_when_asked() {
    let (stages, run) = dockerfile();
    let text = read("Dockerfile");
    let chooses = text.contains("ARG BINARIES=source")
        && text.contains("FROM binaries-${BINARIES} AS binaries");
    assert!(
        chooses,
        "the runtime's binaries are chosen by ARG BINARIES (default source)"
    );
    assert_eq!(run.copies_from_stages, ["binaries"], "COPY --from");
    let named = |n: &str| stages.iter().find(|s| s.name.as_deref() == Some(n));
    let prebuilt = named("binaries-prebuilt").expect("a binaries-prebuilt stage");
    assert_eq!(prebuilt.from, "scratch");
    let from_folder = [("docker/prebuilt/".to_string(), PathBuf::from("/dist/bin"))];
    assert_eq!(prebuilt.copies, from_folder, "binaries-prebuilt's COPY");
    let installs = stages[0].runs.iter().any(|r| r.contains("-t /dist/bin"));
    assert!(
        installs,
        "the build stage installs the binaries to /dist/bin"
    );
    let used = default_build(&stages, &run);
    let reads = used
        .iter()
        .any(|&i| stages[i].name.as_deref() == Some("binaries-prebuilt"));
    assert!(!reads, "a default build uses binaries-prebuilt");
    let ignore = Ignore::parse(&read(".dockerignore"));
    assert!(
        !ignore.excluded("docker/prebuilt/taskspace"),
        ".dockerignore drops them"
    );
    let ignored = read(".gitignore")
        .lines()
        .any(|l| l.trim() == "/docker/prebuilt/");
    assert!(ignored, ".gitignore: /docker/prebuilt/");
    let copies = format!("for b in {}; do", BINARIES.join(" "));
    assert!(
        read("docker/run_compose.sh").contains(&copies),
        "run_compose.sh: {copies}"
    );
}

#[test]
fn dockerfile_builds_lean_in_rust_and_runs_slim_as_non_root() {
    let (stages, run) = dockerfile();
    let build = &stages[0];
    // The build image is an official Rust image new enough for the workspace.
    let minor = |v: &str| v.strip_prefix("1.")?.split(['.', '-']).next()?.parse().ok();
    let manifest: toml_edit::DocumentMut = read("Cargo.toml").parse().expect("Cargo.toml");
    let rust = manifest["workspace"]["package"]["rust-version"].as_str();
    let want: u32 = rust.and_then(minor).expect("rust-version = \"1.N\"");
    let (image, tag) = build.from.split_once(':').expect("a tagged build image");
    let floating = ["1", "latest"].contains(&tag) || tag.starts_with("1-");
    let floating = floating || tag.starts_with("bookworm");
    let new_enough = image == "rust" && minor(tag).map_or(floating, |m| m >= want);
    assert!(new_enough, "{}: not rust 1.{want} or newer", build.from);
    // It builds in release, without debug info (most of their size), every binary run.
    let cargo = build.runs.iter().find(|r| r.contains("cargo build"));
    let cargo = cargo.expect("a cargo build RUN");
    let words: Vec<&str> = cargo.split_whitespace().collect();
    let bin = |b: &&str| words.windows(2).any(|w| w == ["--bin", b]);
    let bins = BINARIES.iter().all(bin) && words.contains(&"--release");
    assert!(bins, "not --release --bin each of {BINARIES:?}: {cargo}");
    let lean = ["DEBUG=false", "STRIP=debuginfo", "STRIP=symbols"];
    let lean = lean.map(|x| format!("CARGO_PROFILE_RELEASE_{x}"));
    let lean = lean.iter().any(|x| cargo.contains(x)) || cargo.contains("strip --strip-debug");
    assert!(lean, "the binaries carry debug info: {cargo}");
    // The target cache outlives builds and cargo goes by mtime: every source folder COPYed
    // into the build is touched before cargo runs, or a source older than the cache's last
    // build ships a stale binary.
    let (before, _) = cargo
        .split_once("-exec touch")
        .expect("sources touched before cargo");
    for (src, _) in &build.copies {
        let src = clean(src);
        let touched = src.starts_with("Cargo.") || before.split_whitespace().any(|w| w == src);
        assert!(
            touched,
            "COPY {src}: not touched before the cached cargo build: {cargo}"
        );
    }
    // The runtime is slim Debian, takes only the binaries from the build, runs as non-root, and
    // its user is not a --system one (useradd warns of a uid above SYS_UID_MAX).
    let slim = run.from.starts_with("debian:") && run.from.ends_with("-slim");
    assert!(slim, "runtime image {}", run.from);
    let [from] = &run.copies_from_stages[..] else {
        panic!(
            "the runtime copies from one stage: {:?}",
            run.copies_from_stages
        )
    };
    assert_eq!(
        resolve(&stages, from).name,
        build.name,
        "COPY --from={from} by default"
    );
    let tools = "apt-get install|cargo|rustc|gcc|build-essential";
    for r in &run.runs {
        let builds = tools.split('|').any(|t| r.contains(t));
        assert!(!builds, "the runtime stage has build tools: {r}");
        let adds = r.contains("useradd") || r.contains("groupadd");
        let system = r.contains("--system") || r.split_whitespace().any(|w| w == "-r");
        assert!(!(adds && system), "a --system account: {r}");
    }
    let user = run.user.as_deref().unwrap_or("root");
    let root = ["root", "0"].contains(&user.split(':').next().unwrap_or(user));
    assert!(!root, "the runtime runs as {user}");
}

#[test]
fn build_context_has_what_the_dockerfile_copies_and_no_build_output() {
    let ignore = Ignore::parse(&read(".dockerignore"));
    let (stages, run) = dockerfile();
    let used = default_build(&stages, &run).into_iter().map(|i| &stages[i]);
    let copies = used.chain([&run]).flat_map(|s| &s.copies);
    let sources: Vec<String> = copies.map(|(src, _)| clean(src)).collect();
    for src in &sources {
        let exists = !src.contains(['*', '?']) && Path::new(ROOT).join(src).exists();
        assert!(exists, "COPY {src}: no such path (globs unchecked)");
        let kept = !ignore.excluded(src) && files_under(src).iter().any(|f| !ignore.excluded(f));
        assert!(kept, "COPY {src}: .dockerignore excludes it (or all in it)");
    }
    // cargo needs every member's manifest and sources, and the lock file for --locked.
    let manifest: toml_edit::DocumentMut = read("Cargo.toml").parse().expect("Cargo.toml");
    let members = manifest["workspace"]["members"].as_array();
    let members = members.expect("workspace.members").iter();
    let files = members.flat_map(|m| files_under(m.as_str().expect("a path")));
    let need =
        |f: &String| f.ends_with(".rs") || f.ends_with(".proto") || f.ends_with("Cargo.toml");
    let top = ["Cargo.toml".to_string(), "Cargo.lock".into()];
    for f in files.filter(need).chain(top) {
        let copied = sources.iter().any(|c| Path::new(&f).starts_with(c));
        let reaches = copied && !ignore.excluded(&f);
        assert!(reaches, "{f}: cargo needs it: not COPYed or ignored");
    }
    // Build output, reports and VCS stay out.
    ignore.assert(
        "target target/debug/taskspace target/release/taskspace-planner server/target/x \
         out/index.html .git .git/HEAD",
        "Cargo.toml Cargo.lock scenarios/clean.json proto/taskspace/v1 server/src/main.rs",
    );
}

#[test]
fn compose_local_script_runs_what_compose_runs() {
    let text = read("scripts/compose-local.sh");
    // Its `NAME=VALUE` lines, with the environment unset (so their defaults).
    let mut vars = BTreeMap::new();
    for (name, value) in text.lines().filter_map(|l| l.split_once('=')) {
        if name.chars().all(|c| c == '_' || c.is_ascii_alphanumeric()) {
            vars.insert(name.to_string(), expand(value.trim_matches('"'), &vars));
        }
    }
    // Invocations of the binaries: `"$BIN/NAME" ARGS...` up to a redirection or `&`.
    let bin = format!("{}/", vars.get("BIN").expect("the script sets BIN"));
    let stop = |w: &&String| w.starts_with(['>', '&', '|', ';', ')']) || w.starts_with("2>");
    let mut runs: Vec<Vec<String>> = Vec::new();
    let joined = text.replace("\\\n", " ");
    for line in joined.lines().filter(|l| !l.trim().starts_with("echo")) {
        let words = shlex::split(line).unwrap_or_default();
        let words = words.iter().map(|w| expand(w, &vars));
        let words: Vec<String> = words.skip_while(|w| !w.starts_with(&bin)).collect();
        let argv = words.iter().take_while(|w| !stop(w));
        runs.push(argv.map(|w| w.replace(&bin, "")).collect());
    }
    runs.retain(|r| !r.is_empty());
    // What compose runs, with the container network and volumes mapped onto loopback and ./.
    let services = compose();
    let local = |a: &String| {
        let mut a = a.replace("0.0.0.0:", "127.0.0.1:");
        for n in services.keys() {
            a = a.replace(&format!("://{n}:"), "://127.0.0.1:");
        }
        let host = services.values().find_map(|s| s.mount(&a));
        host.map_or(a.clone(), |h| h.trim_start_matches("./").into())
    };
    let lines = services.values().flat_map(Service::command_lines);
    let lines = lines.map(|l| l.iter().map(local).collect::<Vec<_>>());
    let missing: Vec<_> = lines.filter(|l| !runs.contains(l)).collect();
    let why = "scripts/compose-local.sh does not run (with its default ports)";
    assert!(missing.is_empty(), "{why} {missing:#?}\nit runs {runs:#?}");
    assert!(text.contains("trap"), "it must stop the servers on exit");
}

#[test]
fn the_entrypoint_runs_the_command_as_the_owner_of_the_report_folder() {
    use std::os::unix::fs::{MetadataExt, PermissionsExt, chown};
    // It is the shipped script, in POSIX sh (the slim image has no bash guarantee), and execs
    // its command (which is then PID 1 and gets SIGTERM), as given or as the folder's owner.
    let (_, image) = dockerfile();
    let installed = Path::new("/usr/local/bin").join(ENTRYPOINT);
    let shipped = |(s, d): &(String, _)| clean(s) == ENTRYPOINT_SRC && *d == installed;
    let shipped = image.entrypoint == [ENTRYPOINT] && image.copies.iter().any(shipped);
    assert!(shipped, "ENTRYPOINT: not {ENTRYPOINT_SRC} as {ENTRYPOINT}");
    let script = read(ENTRYPOINT_SRC);
    let musts = "exec \"$@\"|exec $as_owner \"$@\"|${TASKSPACE_OUT:-/out}";
    let lacks: Vec<_> = musts.split('|').filter(|w| !script.contains(w)).collect();
    let sh = script.starts_with("#!/bin/sh\n");
    assert!(sh && lacks.is_empty(), "{ENTRYPOINT_SRC} lacks {lacks:?}");
    // The demo writes to /out, the folder's default; it starts as root by default (so that the
    // entrypoint runs it as the owner of ./out); the servers run as the image's non-root USER.
    let services = compose();
    let demo = services.get("demo").expect("a demo service");
    assert_eq!(demo.mount("/out"), Some("./out"), "the demo's volumes");
    assert_eq!(flag(&demo.command, "--report"), "/out");
    let user = expand(demo.user.as_deref().unwrap_or_default(), &BTreeMap::new());
    let root = ["0:0", "0", "root", "root:root"].contains(&&*user);
    assert!(root, "demo user {:?} is {user} by default", demo.user);
    for (name, s) in services.iter().filter(|(n, _)| *n != "demo") {
        assert!(s.user.is_none(), "service {name}: a user of its own");
    }
    // Run on the host, with `TASKSPACE_OUT=dir`: (exit code, stdout, stderr). The command shows
    // its parent, this process if each step `exec`s, and its user, group and groups.
    let pid = std::process::id();
    let dir = std::env::temp_dir().join(format!("taskspace-entrypoint-{pid}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp folder");
    let text = |b: &[u8]| String::from_utf8_lossy(b).trim().to_string();
    let run = |argv: &[&str]| {
        let mut cmd = Command::new("sh");
        cmd.arg(Path::new(ROOT).join(ENTRYPOINT_SRC)).args(argv);
        let o = cmd.env("TASKSPACE_OUT", &dir).output().expect("sh runs");
        (o.status.code(), text(&o.stdout), text(&o.stderr))
    };
    let mode = |m| std::fs::set_permissions(&dir, PermissionsExt::from_mode(m));
    let show = ["sh", "-c", "echo $PPID $(id -u) $(id -g) $(id -G)"];
    let (code, _, err) = run(&[]);
    assert_eq!(code, Some(2), "no command: {err}");
    let direct = Command::new("sh").args(&show[1..]).output();
    let direct = text(&direct.expect("sh runs").stdout);
    let as_root = direct.split(' ').nth(1) == Some("0");
    if !as_root || Command::new("setpriv").arg("--version").output().is_err() {
        // Not root (or no util-linux): the command runs as is, as this user, in the same process.
        let (code, out, err) = run(&show);
        assert_eq!((code, out), (Some(0), direct), "stderr: {err}");
        eprintln!("(not root or no setpriv: only the non-root path of {ENTRYPOINT_SRC} was run)");
    } else {
        // Root, folder owned by 1000:1000: the command runs as 1000:1000, no other groups,
        // in the same process (exec), and what it writes belongs to 1000:1000.
        chown(&dir, Some(1000), Some(1000)).expect("chown");
        let (code, out, err) = run(&show);
        let want = (Some(0), format!("{pid} 1000 1000 1000"));
        assert_eq!((code, out), want, "stderr: {err}");
        // Started as non-root (setpriv here too): as given, in the same process (exec).
        let mut o = Command::new("setpriv");
        o.args(["--reuid=1000", "--regid=1000", "--clear-groups", "--", "sh"]);
        o.arg(Path::new(ROOT).join(ENTRYPOINT_SRC)).args(show);
        let o = o.env("TASKSPACE_OUT", &dir).output().expect("setpriv runs");
        let non_root = (o.status.code(), text(&o.stdout));
        assert_eq!(non_root, want, "as non-root: {}", text(&o.stderr));
        run(&["sh", "-c", "echo x > \"$TASKSPACE_OUT/f\""]);
        let m = std::fs::metadata(dir.join("f")).expect("the command wrote f");
        assert_eq!((m.uid(), m.gid()), (1000, 1000), "its file's owner");
        // An owner who cannot write it: refused, with what to do, and the command not run.
        mode(0o500).expect("chmod");
        let (code, out, err) = run(&show);
        let refused = out.is_empty() && err.contains("chmod u+rwx out");
        assert!(code == Some(1) && refused, "{code:?} `{out}` {err}");
        // Root's folder: stays root, and says how to get files of your own.
        mode(0o755).expect("chmod");
        chown(&dir, Some(0), Some(0)).expect("chown");
        let (code, out, err) = run(&show);
        let root = out.starts_with(&format!("{pid} 0 0")) && err.contains("mkdir -p out");
        assert!(code == Some(0) && root, "{code:?} `{out}` {err}");
    }
    std::fs::remove_dir_all(&dir).expect("rm temp folder");
}

// The checkers themselves can fail ------------------------------------------------------------
#[test]
fn the_checkers_refuse_what_they_should() {
    let good = "taskspace-planner --listen 0.0.0.0:50051; taskspace-sim serve --listen \
                0.0.0.0:50052; taskspace run scenarios/clean.json --planner http://p:1 --report /out";
    let bad = "taskspace-planner --lsten 0.0.0.0:50051; taskspace-planner serve --listen \
               0.0.0.0:50051; taskspace-sim probe --listen 127.0.0.1:50052; taskspace-sim \
               --listen; taskspace run; taskspace run a.json b.json; taskspace run a.json \
               --server http://x:1; grpcurl -plaintext localhost:50051 list";
    for (lines, ok) in [(good, true), (bad, false)] {
        for l in lines.split("; ") {
            let argv: Vec<String> = l.split_whitespace().map(String::from).collect();
            assert_eq!(check_argv(&argv).is_ok(), ok, "accepted? {l}");
        }
    }
    // The .dockerignore matcher: `target` only at the top, `**` any number of segments, a folder's
    // match excludes its contents, `!` re-includes, patterns are cleaned, `?` is one character.
    let i = Ignore::parse("target\n**/*.tmp\nout/*\n!out/keep\n/data\n./x/\n!y\ny/z?\n");
    let out = "target/x/y c.tmp a/b/c.tmp a/b.tmp/c/d out/x data/mit-push/README.md x/y y/z1";
    i.assert(out, "sim/target out out/keep y y/z12 scenarios/clean.json");
    // The last match wins, even on a parent folder.
    Ignore::parse("!out/keep\nout\n").assert("out/keep", "");
    // The readers of variables (as sh and compose expand them), flags and addresses.
    let vars = BTreeMap::from([("A".to_string(), "1".to_string())]);
    assert_eq!(expand("$A:${A}/${B:-2}${A:-3}$B", &vars), "1:1/21$B");
    let argv = ["--x=1", "--xy", "2"].map(String::from);
    assert_eq!((flag(&argv, "--x"), flag(&argv, "--xy")), ("1", "2"));
    assert_eq!(host_port("http://p:1/"), ("p", 1));
    // The compile-time readers: literals only, relative to the source, comments skipped.
    let src = "const T: &str = include_str!(\"../../scenarios/a.json\"); // include!(\"x.rs\")\n\
               static B: &[u8] = include_bytes!(concat!(env!(\"OUT_DIR\"), \"/d.bin\"));\n\
               include!( \"gen/x.rs\");";
    let found = embedded_paths(
        "client/src/generate.rs",
        &format!("{src} \"include!(\", \"\""),
    );
    assert_eq!(found, ["scenarios/a.json", "client/src/gen/x.rs"]);
    let build = r#"const P: &[&str] = &["taskspace/v1/scene.proto", "no/such.proto"]; f("{x}");"#;
    assert_eq!(
        build_script_paths("proto", build),
        ["proto/taskspace/v1/scene.proto"]
    );
}
