//! Scenario and model JSON text → the client's readers (scenario, models, references) and the
//! sim's scene reader → the wire request → the planner's validation. Never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use taskspace_client::scenario::{ModelsFile, Scenario};
use taskspace_physics::SceneSpec;
use taskspace_proto::{EvaluateJob, PlanJob, v1};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(s) = Scenario::from_json(text, "fuzz") {
        let scene = s.scene(None);
        let objective = s.objective();
        let _ = EvaluateJob::try_from(&v1::EvaluateRequest {
            scene: Some(scene.clone()),
            objective: Some(objective.clone()),
        });
        if let Ok(models) = s.reference_models() {
            let _ = PlanJob::try_from(&v1::PlanRequest {
                scene: Some(scene),
                objective: Some(objective),
                models,
                options: None,
                target_poses: vec![],
                warm_start: vec![],
            });
        }
    }
    if let Ok(m) = ModelsFile::from_json(text, "fuzz") {
        let _ = m.to_wire("fuzz");
        let _ = m.mean_of("a", "b", "push+x");
    }
    if let Ok(scene) = SceneSpec::from_scenario_json(text) {
        let _ = scene.validate();
    }
});
