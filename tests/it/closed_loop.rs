//! The closed loop end to end against in-process servers: learn → plan → execute → replan on
//! tset3, then the report; and the same on the overhead camera (`--observe camera`).

use std::collections::BTreeMap;
use taskspace_client::learn::{self, LearnSettings, stopping::StoppingRule};
use taskspace_client::plan::{connect, connect_bridge};
use taskspace_client::run::{RunSettings, Services, run_loop};
use taskspace_client::scenario::Pose;
use taskspace_proto::v1;
use taskspace_tests::{scenario, start_planner, start_sim};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn learn_plan_execute_replan_on_tset3() {
    let planner = start_planner(Default::default()).await;
    let sim = start_sim().await;
    let s = scenario("tset3");
    let mut services = Services {
        planner: connect(&planner.url).await.unwrap(),
        bridge: connect_bridge(&sim.url, &Default::default()).await.unwrap(),
    };
    let noise = v1::SimSettings {
        position_noise: 0.001,
        angle_noise: 0.005,
        seed: 5,
        ..Default::default()
    };
    let dir = std::env::temp_dir().join(format!("taskspace-loop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let settings = LearnSettings {
        rule: StoppingRule {
            min_samples: 3,
            max_samples: 8,
            ..Default::default()
        },
        sim: noise,
        ..Default::default()
    };
    let learned = learn::learn(
        &mut services.bridge,
        &s,
        &settings,
        &dir.join("samples.jsonl"),
        None,
    )
    .await
    .unwrap();
    assert_eq!(
        learned.models.objects.len(),
        3,
        "one model per movable object"
    );
    assert!(learned.pushes >= 3 * 6 * 3);
    let push_x = &learned.models.objects["plate-1"]["push+x"];
    // The bridge pushes 5 cm; a plate slides most of it, straight (the reference model: 4.5 cm).
    assert!(
        (0.04..0.06).contains(&push_x.mean[0])
            && push_x.mean[1].abs() < 0.01
            && push_x.mean[2].abs() < 0.1,
        "push+x moves a plate about 5 cm along +x: {:?}",
        push_x.mean
    );

    // The learned model predicts a fresh push within its stated spread (5 sigma + 3 mm / 0.05 rad
    // for the camera noise and the few samples).
    let world = services
        .bridge
        .create_world(v1::CreateWorldRequest {
            scene: Some(s.scene(None)),
            settings: Some(v1::SimSettings { seed: 77, ..noise }),
        })
        .await
        .unwrap()
        .into_inner()
        .world_id;
    let fresh = services
        .bridge
        .apply_primitive(v1::ApplyPrimitiveRequest {
            world_id: world,
            object_id: "plate-1".into(),
            primitive: v1::Primitive::PushPosX as i32,
            distance: None,
        })
        .await
        .unwrap()
        .into_inner()
        .displacement
        .expect("a displacement");
    let sd = |k: usize| {
        push_x
            .covariance
            .map_or(push_x.std.map_or(0.0, |s| s[k]), |c| {
                c[k][k].max(0.0).sqrt()
            })
    };
    for (k, (got, slack)) in [(fresh.dx, 0.003), (fresh.dy, 0.003), (fresh.dtheta, 0.05)]
        .into_iter()
        .enumerate()
    {
        assert!(
            (got - push_x.mean[k]).abs() <= 5.0 * sd(k) + slack,
            "component {k}: pushed {got}, the model says {} ± {}",
            push_x.mean[k],
            sd(k)
        );
    }

    let run = RunSettings {
        // This run also pins the straighten repair.
        straighten: true,
        ..taskspace_tests::node_capped_run(noise)
    };
    let record = run_loop(
        &mut services,
        &s,
        &learned.models,
        &run,
        (learned.pushes, 0.0),
        None,
    )
    .await
    .unwrap();
    let m = &record.summary;
    assert!(m.pushes > 0 && !record.plans.is_empty());
    assert_eq!(m.pushes, record.steps.len(), "every push is recorded");
    assert_eq!(
        m.replans,
        record.plans.len() - 1,
        "every replan is recorded"
    );
    assert!(m.replans >= 1, "at least the straighten repair");
    for p in &record.plans[2..] {
        assert!(
            [
                "drift",
                "blocked",
                "plan ended",
                "invalid state",
                "escalated"
            ]
            .contains(&p.why.as_str()),
            "a replan says why: {}",
            p.why
        );
    }
    assert!(
        m.final_cost < m.initial_cost,
        "the loop never ends worse than it started: {} -> {}",
        m.initial_cost,
        m.final_cost
    );
    assert_eq!(record.plans[0].why, "first");
    assert_eq!(
        record.plans[1].why, "straighten",
        "the kept target's straight routes"
    );
    assert!(
        !m.stop.starts_with("push budget") && !m.stop.starts_with("plan limit"),
        "an honest stop, not a budget: {}",
        m.stop
    );
    assert!(m.pushes < 150);
    assert!(
        m.final_cost < m.initial_cost - 0.3,
        "the loop lowers the observed cost: {} -> {}",
        m.initial_cost,
        m.final_cost
    );
    // Every observed state is valid.
    for step in &record.steps {
        let eval = evaluate(&mut services, &step.observed).await;
        assert!(
            eval.valid,
            "observed state after {} {} (predicted {:?}, observed {:?}) breaks {:?}",
            step.object,
            step.primitive,
            step.predicted,
            step.observed.get(&step.object),
            eval.violations
        );
    }
    assert!(m.final_valid);
    // It closes most of the gap to the best known optimum, landing with shorter pushes.
    let reference = taskspace_client::scenario::load_references(
        &taskspace_tests::scenarios_dir().join("reference.json"),
    )
    .unwrap()["tset3"]
        .c_opt;
    let gap = (m.initial_cost - m.final_cost) / (m.initial_cost - reference);
    assert!(gap > 0.85, "closed {gap:.2} of the gap to {reference}");
    assert!(
        record.steps.iter().any(|s| s.fraction < 1.0),
        "some pushes are shortened to land"
    );

    taskspace_client::report::write(&dir, &s, &record).unwrap();
    let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
    for o in &s.objects {
        assert!(html.contains(&o.id), "the report names {}", o.id);
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).unwrap()).unwrap();
    // run.json is the record, value for value.
    assert_eq!(json["pushes"], m.pushes);
    assert_eq!(json["replans"], m.replans);
    assert_eq!(
        json["steps"].as_array().map(Vec::len),
        Some(record.steps.len())
    );
    assert_eq!(
        json["plans"].as_array().map(Vec::len),
        Some(record.plans.len())
    );
    assert!((json["final_cost"].as_f64().unwrap() - m.final_cost).abs() < 1e-12);
    for o in &s.objects {
        assert!(
            json["final_observed_poses"].get(&o.id).is_some(),
            "run.json has the final pose of {}",
            o.id
        );
    }
    assert!(html.contains("<svg"), "the report draws the table");
    std::fs::remove_dir_all(&dir).unwrap();

    async fn evaluate(
        services: &mut Services,
        poses: &BTreeMap<String, Pose>,
    ) -> v1::EvaluateResponse {
        let s = scenario("tset3");
        services
            .planner
            .evaluate(v1::EvaluateRequest {
                scene: Some(s.scene(Some(poses))),
                objective: Some(s.objective()),
            })
            .await
            .unwrap()
            .into_inner()
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn on_a_camera_the_loop_learns_and_runs_from_pictures_and_is_judged_on_the_truth() {
    use taskspace_client::sight::Sight;
    let planner = start_planner(Default::default()).await;
    let sim = start_sim().await;
    let s = scenario("tset3");
    let mut services = Services {
        planner: connect(&planner.url).await.unwrap(),
        bridge: connect_bridge(&sim.url, &Default::default()).await.unwrap(),
    };
    let sim_settings = v1::SimSettings {
        seed: 9,
        ..Default::default()
    };
    let dir = std::env::temp_dir().join(format!("taskspace-camera-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let learned = learn::learn(
        &mut services.bridge,
        &s,
        &LearnSettings {
            rule: StoppingRule {
                min_samples: 3,
                max_samples: 3,
                ..Default::default()
            },
            share_class: true,
            sim: sim_settings,
            sight: Sight::Camera,
            ..Default::default()
        },
        &dir.join("samples.jsonl"),
        None,
    )
    .await
    .unwrap();
    let push_x = &learned.models.classes["plate"]["push+x"];
    assert!(
        (0.04..0.06).contains(&push_x.mean[0]) && push_x.mean[1].abs() < 0.01,
        "read off the pictures, push+x moves a plate about 5 cm along +x: {:?}",
        push_x.mean
    );
    let rot = &learned.models.classes["platter"]["rot+"];
    assert!(
        rot.mean[2] > 0.02,
        "rot+ turns the platter counter-clockwise: {:?}",
        rot.mean
    );

    let run = RunSettings {
        sight: Sight::Camera,
        ..taskspace_tests::node_capped_run(sim_settings)
    };
    let record = run_loop(&mut services, &s, &learned.models, &run, (0, 0.0), None)
        .await
        .unwrap();
    let m = &record.summary;
    let camera = record.camera.as_ref().expect("the camera's tally");
    assert_eq!(
        camera.frames,
        m.pushes + 1,
        "a picture at the start and after each push"
    );
    let truth = record
        .final_true_poses
        .as_ref()
        .expect("the sim's ground truth");
    for (id, seen) in &record.final_observed_poses {
        let t = &truth[id];
        assert!(
            (seen.x - t.x).hypot(seen.y - t.y) < 0.003,
            "{id} read at {seen:?}, truly at {t:?}"
        );
    }
    let true_cost = m.true_final_cost.expect("the truth's cost");
    assert!(
        true_cost < m.initial_cost - 0.3 && m.true_final_valid == Some(true),
        "what really happened: {} -> {true_cost}",
        m.initial_cost
    );
    taskspace_client::report::write(&dir, &s, &record).unwrap();
    let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
    assert!(
        html.contains("data:image/png;base64,"),
        "the last picture is in the report"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).unwrap()).unwrap();
    assert!(json["final_true_poses"]["platter-1"]["theta"].is_number());
    assert_eq!(json["camera"]["frames"], camera.frames);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[tokio::test]
async fn an_interrupted_learn_resumes_without_losing_a_sample() {
    let sim = start_sim().await;
    let s = scenario("clean");
    let mut bridge = connect_bridge(&sim.url, &Default::default()).await.unwrap();
    let dir = std::env::temp_dir().join(format!("taskspace-resume-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("samples.jsonl");
    let rule = StoppingRule {
        min_samples: 3,
        max_samples: 5,
        ..Default::default()
    };
    let full = LearnSettings {
        rule,
        ..Default::default()
    };
    let first = learn::learn(&mut bridge, &s, &full, &log, None)
        .await
        .unwrap();
    // The log's first line is its header (the scene), then one line per push.
    let lines = std::fs::read_to_string(&log).unwrap().lines().count() - 1;
    assert_eq!(lines, first.pushes, "every push is logged");
    // Cut the log as an interruption would, mid-way through and mid-line.
    let text = std::fs::read_to_string(&log).unwrap();
    let keep: Vec<&str> = text.lines().take(1 + lines / 2).collect();
    std::fs::write(
        &log,
        format!(
            "{}\n{}",
            keep.join("\n"),
            &text.lines().nth(1 + lines / 2).unwrap()[..10]
        ),
    )
    .unwrap();
    let second = learn::learn(&mut bridge, &s, &full, &log, None)
        .await
        .unwrap();
    assert_eq!(second.resumed, lines / 2, "the whole lines are read back");
    assert!(
        second.pushes < first.pushes,
        "resuming pushes less than starting over"
    );
    // The kept samples are still the first ones of each model.
    let again = std::fs::read_to_string(&log).unwrap();
    assert!(again.starts_with(&keep.join("\n")));
    std::fs::remove_dir_all(&dir).unwrap();
}
