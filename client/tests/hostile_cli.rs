//! The independent client's findings against the `taskspace` binary itself (issue 25, rows
//! 8, 10, 11): the real binary, run with the embedded planner and sim, on files in a scratch
//! folder. (Here rather than in `tests/`: cargo gives `CARGO_BIN_EXE_taskspace` only to the
//! integration tests of the crate that owns the binary.)

use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// A scratch folder of its own per test.
fn scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("taskspace-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A shipped scenario's path.
fn shipped(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../scenarios/{name}.json"))
}

/// A shipped scenario as JSON.
fn shipped_json(name: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(shipped(name)).unwrap()).unwrap()
}

/// Runs `taskspace ARGS` in `dir` with `env` set (and `RUST_BACKTRACE=1`, as the hostile
/// client had it), stderr not a terminal.
fn taskspace(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_taskspace"));
    cmd.args(args)
        .current_dir(dir)
        .env("RUST_BACKTRACE", "1")
        .env_remove("RUST_LIB_BACKTRACE")
        .env_remove("RUST_LOG");
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The lines of a legacy (header-less) sample log: one sample of `object` per primitive.
fn log_lines(object: &str, primitive: &str, displacement: [f64; 3]) -> String {
    let line = json!({"key": object, "object": object, "primitive": primitive,
                      "displacement": displacement});
    format!("{line}\n")
}

/// Learning flags that keep a learn short (2 pushes per model).
const QUICK: [&str; 4] = ["--min-samples", "2", "--max-samples", "2"];

#[test]
fn row8_resuming_a_log_of_another_scene_is_refused_by_line_and_keeps_the_log() {
    let dir = scratch("other-scene");
    // A log learned on clean (eraser), resumed for tset3 (plates): the scenes would mix.
    let log = format!(
        "{}{}",
        log_lines("eraser", "push+x", [0.04, 0.0, 0.001]),
        log_lines("eraser", "push-x", [-0.04, 0.0, 0.0])
    );
    std::fs::write(dir.join("m.samples.jsonl"), &log).unwrap();
    let tset3 = shipped("tset3");
    let mut args = vec!["learn", tset3.to_str().unwrap(), "--out", "m.json"];
    args.extend(QUICK);
    let o = taskspace(&dir, &args, &[]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("m.samples.jsonl line 1") && e.contains("another scene"),
        "{e}"
    );
    assert!(!dir.join("m.json").exists(), "no models file is written");
    assert_eq!(
        std::fs::read_to_string(dir.join("m.samples.jsonl")).unwrap(),
        log,
        "nothing recorded is lost"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn row8_unknown_primitives_and_huge_displacements_in_a_log_are_refused_and_never_null() {
    let dir = scratch("bad-lines");
    let tset3 = shipped("tset3");
    for (bad, why) in [
        (log_lines("plate-1", "push+z", [0.04, 0.0, 0.0]), "push+z"),
        (
            log_lines("plate-1", "push+x", [1e300, 0.0, 0.0]),
            "diagonal",
        ),
    ] {
        let log = format!("{}{bad}", log_lines("plate-1", "push+x", [0.04, 0.0, 0.0]));
        std::fs::write(dir.join("m.samples.jsonl"), &log).unwrap();
        let mut args = vec!["learn", tset3.to_str().unwrap(), "--out", "m.json"];
        args.extend(QUICK);
        let o = taskspace(&dir, &args, &[]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{why}: {e}");
        assert!(e.contains("line 2") && e.contains(why), "{e}");
        if let Ok(models) = std::fs::read_to_string(dir.join("m.json")) {
            assert!(!models.contains("null"), "{models}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// tset3 with `edit` applied, written to `dir/NAME.json`.
fn edited(dir: &Path, name: &str, edit: impl FnOnce(&mut Value)) -> PathBuf {
    let mut s = shipped_json("tset3");
    edit(&mut s);
    let path = dir.join(format!("{name}.json"));
    std::fs::write(&path, serde_json::to_string_pretty(&s).unwrap()).unwrap();
    path
}

#[test]
fn row10_plan_on_an_invalid_start_exits_3() {
    let dir = scratch("invalid-start");
    let off = edited(&dir, "off", |s| {
        s["objects"][0]["pose"]["x"] = json!(50.0);
    });
    let overlap = edited(&dir, "overlap", |s| {
        let pose = s["objects"][0]["pose"].clone();
        s["objects"][1]["pose"] = pose;
    });
    for start in [off, overlap] {
        let o = taskspace(
            &dir,
            &["plan", start.to_str().unwrap(), "--budget-ms", "300"],
            &[],
        );
        assert!(stdout(&o).contains("INVALID_START"), "{}", stdout(&o));
        assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn row11_errors_name_their_path_without_backtrace_or_colour() {
    let dir = scratch("errors");
    let o = taskspace(&dir, &["plan", "missing.json"], &[("RUST_LOG", "debug")]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("error: reading missing.json: "), "{e}");
    assert!(!e.contains("backtrace"), "{e}");
    // Debug logging of the embedded services, on a non-terminal stderr, has no escapes.
    let tset3 = shipped("tset3");
    let o = taskspace(
        &dir,
        &["plan", tset3.to_str().unwrap(), "--budget-ms", "200"],
        &[("RUST_LOG", "debug")],
    );
    let e = stderr(&o);
    assert!(e.lines().count() > 1, "the services logged: {e}");
    assert!(!e.contains('\u{1b}'), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn row11_an_output_that_cannot_be_written_fails_before_the_work() {
    let dir = scratch("outputs");
    let tset3 = shipped("tset3");
    let t = Instant::now();
    let o = taskspace(
        &dir,
        &[
            "plan",
            tset3.to_str().unwrap(),
            "--budget-ms",
            "30000",
            "--out",
            "no/such/dir/plan.json",
        ],
        &[],
    );
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("no/such/dir/plan.json"), "{e}");
    assert!(t.elapsed() < Duration::from_secs(20), "{:?}", t.elapsed());
    // A report folder that is a file, for run: refused before learning.
    std::fs::write(dir.join("report"), "not a folder").unwrap();
    let o = taskspace(
        &dir,
        &["run", tset3.to_str().unwrap(), "--report", "report"],
        &[],
    );
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("report"), "{e}");
    assert!(
        !dir.join("models.samples.jsonl").exists(),
        "nothing was learned"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn row11_files_beginning_with_a_byte_order_mark_are_read() {
    let dir = scratch("bom");
    let text = std::fs::read_to_string(shipped("tset3")).unwrap();
    std::fs::write(dir.join("bom.json"), format!("\u{feff}{text}")).unwrap();
    let s = shipped_json("tset3");
    let models = json!({"classes": s["reference_models"]});
    std::fs::write(dir.join("models.json"), format!("\u{feff}{models}")).unwrap();
    let o = taskspace(
        &dir,
        &[
            "plan",
            "bom.json",
            "--models",
            "models.json",
            "--budget-ms",
            "300",
        ],
        &[],
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(dir.join("plan.json").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
