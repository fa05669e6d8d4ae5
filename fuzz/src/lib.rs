//! Seeds for the fuzz targets, from the shipped scenarios: with `FUZZ_SEEDS_DIR` set, a
//! target's init writes its encoded seed requests there (scripts/fuzz.sh does this once per
//! corpus), and fuzzing starts from real requests rather than from nothing.

use prost::Message;
use std::path::{Path, PathBuf};
use taskspace_client::scenario::Scenario;
use taskspace_proto::v1;

/// The repository's shipped scenarios.
pub fn scenarios() -> Vec<(String, Scenario)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return out;
    };
    let mut paths: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    paths.sort();
    for path in paths {
        if path.extension().is_some_and(|e| e == "json")
            && let Ok(s) = Scenario::load(&path)
        {
            let name = path.file_stem().unwrap().to_string_lossy().into_owned();
            out.push((name, s));
        }
    }
    out
}

/// Every shipped scenario as a `PlanRequest` with its reference models, 200 nodes.
pub fn plan_requests() -> Vec<(String, v1::PlanRequest)> {
    scenarios()
        .into_iter()
        .filter_map(|(name, s)| {
            Some((
                name,
                v1::PlanRequest {
                    scene: Some(s.scene(None)),
                    objective: Some(s.objective()),
                    models: s.reference_models().ok()?,
                    options: Some(v1::PlannerOptions {
                        max_nodes: 200,
                        ..Default::default()
                    }),
                    target_poses: vec![],
                    warm_start: vec![],
                },
            ))
        })
        .collect()
}

/// The bridge target's inputs: a first byte choosing the message (0 CreateWorld, 1
/// ApplyPrimitive, 2 ApplyTipPath), then its encoding.
pub fn bridge_requests() -> Vec<(String, Vec<u8>)> {
    let tagged = |tag: u8, m: &dyn Fn(&mut Vec<u8>)| {
        let mut v = vec![tag];
        m(&mut v);
        v
    };
    let mut out = Vec::new();
    for (name, s) in scenarios() {
        let create = v1::CreateWorldRequest {
            scene: Some(s.scene(None)),
            settings: None,
        };
        out.push((
            format!("create-{name}"),
            tagged(0, &|v| create.encode(v).unwrap()),
        ));
    }
    for (p, id) in [(1, "plate-1"), (3, "platter-1"), (5, "plate-2")] {
        let push = v1::ApplyPrimitiveRequest {
            world_id: "w".into(),
            object_id: id.into(),
            primitive: p,
            distance: if p == 3 { Some(0.02) } else { None },
        };
        out.push((format!("push-{p}"), tagged(1, &|v| push.encode(v).unwrap())));
    }
    let tip = v1::ApplyTipPathRequest {
        world_id: "w".into(),
        waypoints: vec![
            v1::TipWaypoint {
                t: 0.0,
                x: 0.8,
                y: 0.3,
            },
            v1::TipWaypoint {
                t: 1.0,
                x: 0.9,
                y: 0.3,
            },
        ],
        object_id: "plate-1".into(),
        height: None,
    };
    out.push(("tip".into(), tagged(2, &|v| tip.encode(v).unwrap())));
    out
}

/// With `FUZZ_SEEDS_DIR` set, writes `target`'s seeds there (once; then fuzzing goes on).
pub fn write_seeds(target: &str) {
    let Some(dir) = std::env::var_os("FUZZ_SEEDS_DIR") else {
        return;
    };
    let dir = PathBuf::from(dir);
    std::fs::create_dir_all(&dir).expect("seed dir");
    let seeds: Vec<(String, Vec<u8>)> = match target {
        "plan_request" => plan_requests()
            .into_iter()
            .map(|(n, r)| (n, r.encode_to_vec()))
            .collect(),
        "bridge_request" => bridge_requests(),
        _ => Vec::new(),
    };
    for (name, bytes) in seeds {
        std::fs::write(dir.join(format!("seed-{name}")), bytes).expect("write seed");
    }
}
