//! The stepping benchmark: CPU time per simulated 5 cm primitive push in a scene (by default
//! the 30-object `scenarios/clean30.json`).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use taskspace_physics::{PhysicsError, Primitive, SceneSpec, StepBound, World, WorldSettings};

/// CPU time the calling thread has used, seconds.
pub fn thread_cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant of the platform.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc == 0 {
        ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
    } else {
        0.0
    }
}

/// What the benchmark measured.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// Objects in the scene.
    pub objects: usize,
    /// Pushes timed.
    pub pushes: usize,
    /// Mean CPU milliseconds per push (tip path, lift and settling).
    pub mean_cpu_ms: f64,
    /// Median CPU milliseconds per push.
    pub median_cpu_ms: f64,
    /// 90th-percentile CPU milliseconds per push.
    pub p90_cpu_ms: f64,
    /// Mean simulated seconds per push.
    pub mean_sim_s: f64,
    /// CPU milliseconds to build the world (objects placed and settled).
    pub build_cpu_ms: f64,
    /// Objects off the table at the end.
    pub fell_off: usize,
}

/// Builds a world from `scene` and times `pushes` primitives on random movable objects on the
/// table (random primitives, seeded), each `WorldSettings::default()` distance (5 cm).
pub fn run(scene: SceneSpec, pushes: usize, seed: u64) -> Result<BenchReport, PhysicsError> {
    let objects = scene.objects.len();
    let ids: Vec<String> = scene
        .objects
        .iter()
        .filter(|o| o.movable)
        .map(|o| o.id.clone())
        .collect();
    let c0 = thread_cpu_seconds();
    let mut world = World::new(scene, WorldSettings::default(), &StepBound::UNBOUNDED)?;
    let build_cpu_ms = (thread_cpu_seconds() - c0) * 1e3;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut times = Vec::with_capacity(pushes);
    let mut sim = 0.0;
    let mut attempts = 0;
    while times.len() < pushes && attempts < 10 * pushes.max(1) && !ids.is_empty() {
        attempts += 1;
        let id = &ids[rng.random_range(0..ids.len())];
        if !world.is_on_table(id)? {
            continue;
        }
        let primitive = Primitive::ALL[rng.random_range(0..Primitive::ALL.len())];
        let (t0, s0) = (thread_cpu_seconds(), world.sim_time());
        world.apply_primitive(id, primitive, None, &StepBound::UNBOUNDED)?;
        times.push((thread_cpu_seconds() - t0) * 1e3);
        sim += world.sim_time() - s0;
    }
    let fell_off = world
        .observe()
        .objects
        .iter()
        .filter(|o| !o.on_table)
        .count();
    let n = times.len().max(1) as f64;
    Ok(BenchReport {
        objects,
        pushes: times.len(),
        mean_cpu_ms: times.iter().sum::<f64>() / n,
        median_cpu_ms: taskspace_physics::mit::quantile(&times, 0.5),
        p90_cpu_ms: taskspace_physics::mit::quantile(&times, 0.9),
        mean_sim_s: sim / n,
        build_cpu_ms,
        fell_off,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bench_runs_on_a_small_scene_and_counts_cpu() {
        let text = std::fs::read_to_string(format!(
            "{}/../scenarios/clean.json",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap();
        let scene = SceneSpec::from_scenario_json(&text).unwrap();
        let r = run(scene, 3, 1).unwrap();
        assert_eq!(r.pushes, 3);
        assert!(r.mean_cpu_ms > 0.0 && r.mean_sim_s > 0.5, "{r:?}");
    }
}
