//! Bridge request bytes (first byte: 0 CreateWorld, 1 ApplyPrimitive, 2 ApplyTipPath) →
//! decode → validate as the server does (polygon points, simulated-time bound) → a
//! time-bounded push in a world. Never a panic, never a non-finite pose.
#![no_main]

use libfuzzer_sys::fuzz_target;
use prost::Message;
use std::cell::RefCell;
use std::time::{Duration, Instant};
use taskspace_physics::{PushOutcome, SceneSpec, StepBound, World, WorldSettings};
use taskspace_proto::sim::{self as conv, ApplyPrimitive, ApplyTipPath, CreateWorld};
use taskspace_proto::v1;

/// Objects a fuzzed scene may have (the server's 500 only make executions slower).
const MAX_OBJECTS: usize = 8;
/// The server's default bound of simulated time per push.
const MAX_SIM_S: f64 = 60.0;

fn bound() -> StepBound {
    StepBound {
        max_sim_s: Some(MAX_SIM_S),
        deadline: Some(Instant::now() + Duration::from_millis(50)),
        ..StepBound::default()
    }
}

fn check(out: taskspace_physics::Result<PushOutcome>) {
    if let Ok(o) = out {
        for ob in &o.observation.objects {
            assert!(
                ob.pose.x.is_finite() && ob.pose.y.is_finite() && ob.pose.theta.is_finite(),
                "a non-finite pose: {ob:?}"
            );
        }
    }
}

thread_local! {
    /// The world pushes run in: tset3, rebuilt every 64 pushes.
    static WORLD: RefCell<(World, usize)> = RefCell::new((tset3(), 0));
}

fn tset3() -> World {
    let text = include_str!("../../scenarios/tset3.json");
    World::new(
        SceneSpec::from_scenario_json(text).unwrap(),
        WorldSettings::default(),
        &StepBound::UNBOUNDED,
    )
    .unwrap()
}

fn in_world(f: impl FnOnce(&mut World)) {
    WORLD.with(|w| {
        let mut w = w.borrow_mut();
        w.1 += 1;
        if w.1 % 64 == 0 {
            w.0 = tset3();
        }
        f(&mut w.0)
    })
}

fuzz_target!(
    init: taskspace_fuzz::write_seeds("bridge_request"),
    |data: &[u8]| {
        let Some((&tag, bytes)) = data.split_first() else {
            return;
        };
        match tag % 3 {
            0 => {
                let Ok(msg) = v1::CreateWorldRequest::decode(bytes) else {
                    return;
                };
                if msg.scene.as_ref().is_some_and(|s| s.objects.len() > MAX_OBJECTS) {
                    return;
                }
                if conv::check_polygon_points(msg.scene.as_ref(), conv::DEFAULT_MAX_POLYGON_POINTS)
                    .is_err()
                {
                    return;
                }
                let Ok(CreateWorld { scene, settings }) = CreateWorld::try_from(&msg) else {
                    return;
                };
                if World::push_duration(&settings) > MAX_SIM_S {
                    return;
                }
                let first = scene.objects.iter().find(|o| o.movable).map(|o| o.id.clone());
                // Settling is bounded as the server bounds it (the first crash this target
                // found: 38 s of settling for plates on a 2.5 cm table).
                let Ok(mut world) = World::new(scene, settings, &bound()) else {
                    return;
                };
                if let Some(id) = first {
                    check(world.apply_primitive(
                        &id,
                        taskspace_physics::Primitive::PushPosX,
                        None,
                        &bound(),
                    ));
                }
            }
            1 => {
                let Ok(msg) = v1::ApplyPrimitiveRequest::decode(bytes) else {
                    return;
                };
                let Ok(ApplyPrimitive {
                    object_id,
                    primitive,
                    distance,
                    ..
                }) = ApplyPrimitive::try_from(&msg)
                else {
                    return;
                };
                in_world(|w| {
                    check(w.apply_primitive(&object_id, primitive, distance, &bound()))
                });
            }
            _ => {
                let Ok(msg) = v1::ApplyTipPathRequest::decode(bytes) else {
                    return;
                };
                if msg.waypoints.len() > 10_000 {
                    return;
                }
                let Ok(ApplyTipPath {
                    path, object_id, ..
                }) = ApplyTipPath::try_from(&msg)
                else {
                    return;
                };
                in_world(|w| check(w.apply_tip_path(&path, object_id.as_deref(), &bound())));
            }
        }
    }
);
