//! LEARN_MODEL (Fig. 2): for every movable object and every primitive, push, observe the
//! displacement in the object frame, and update a running Gaussian until its mean is known.
//!
//! Each object is learned in a world of its own on the bridge, alone at the table's centre, so
//! pushes never touch other objects; when it has drifted more than `recentre_after` from the
//! centre (or left the table), the world is reset through the bridge (`ResetWorld`). Every
//! sample is appended to the sample log as it arrives; an interrupted learn resumes from it.

pub mod samples;
pub mod stopping;
pub mod welford;

use crate::scenario::{GaussianSpec, ModelsFile, ObjectSpec, PoseSpec, Scenario};
use indicatif::ProgressBar;
use samples::{Sample, SampleLog};
use std::collections::BTreeMap;
use std::path::Path;
use stopping::StoppingRule;
use taskspace_core::Primitive;
use taskspace_proto::v1;
use taskspace_proto::v1::bridge_client::BridgeClient;
use tonic::transport::Channel;
use welford::RunningGaussian;

/// How to learn.
#[derive(Clone, Debug)]
pub struct LearnSettings {
    /// When to stop each (object, primitive).
    pub rule: StoppingRule,
    /// Pool the samples of objects of one class into one model per class.
    pub share_class: bool,
    /// Reset the object's world once it is this far from the centre (m).
    pub recentre_after: f64,
    /// The bridge's settings for the learning worlds (noise, seed).
    pub sim: v1::SimSettings,
}

impl Default for LearnSettings {
    fn default() -> Self {
        LearnSettings {
            rule: StoppingRule::default(),
            share_class: false,
            recentre_after: 0.1,
            sim: v1::SimSettings::default(),
        }
    }
}

/// The models learned, and how many pushes it took in this session.
pub struct Learned {
    /// Per object id (or per class with `share_class`), per primitive.
    pub models: ModelsFile,
    /// Pushes made now (samples already in the log are not counted).
    pub pushes: usize,
    /// Samples read back from the log.
    pub resumed: usize,
}

/// The key of an object's model.
fn key_of(o: &ObjectSpec, share_class: bool) -> String {
    if share_class {
        format!("class:{}", o.class)
    } else {
        o.id.clone()
    }
}

/// Learns every movable object's model of `scenario` on the bridge, logging to `log_path`.
pub async fn learn(
    bridge: &mut BridgeClient<Channel>,
    scenario: &Scenario,
    settings: &LearnSettings,
    log_path: &Path,
    bar: Option<&ProgressBar>,
) -> anyhow::Result<Learned> {
    let (mut log, old) = SampleLog::open(log_path)?;
    let resumed = old.len();
    let mut gaussians: BTreeMap<(String, String), RunningGaussian> = BTreeMap::new();
    for s in &old {
        gaussians
            .entry((s.key.clone(), s.primitive.clone()))
            .or_default()
            .push(s.displacement);
    }
    let movable: Vec<&ObjectSpec> = scenario.objects.iter().filter(|o| o.movable).collect();
    let total = movable.len() as u64 * 6 * settings.rule.max_samples;
    if let Some(b) = bar {
        b.set_length(total);
    }
    let mut pushes = 0;
    for o in &movable {
        let key = key_of(o, settings.share_class);
        let mut world = LearningWorld::create(bridge, scenario, o, &settings.sim).await?;
        for p in Primitive::ALL {
            let g = gaussians
                .entry((key.clone(), p.name().to_string()))
                .or_default();
            while !settings.rule.done(g) {
                let d = world.push(bridge, p, settings.recentre_after).await?;
                let sample = Sample {
                    key: key.clone(),
                    object: o.id.clone(),
                    primitive: p.name().into(),
                    displacement: d,
                };
                log.append(&sample)?;
                g.push(d);
                pushes += 1;
                if let Some(b) = bar {
                    b.set_message(format!(
                        "{} {}: n={} sem={:.1} mm",
                        o.id,
                        p,
                        g.count(),
                        g.standard_error()[0].max(g.standard_error()[1]) * 1e3
                    ));
                    b.inc(1);
                }
            }
        }
        world.close(bridge).await;
    }
    Ok(Learned {
        models: models_file(&gaussians),
        pushes,
        resumed,
    })
}

/// The model file of the learned Gaussians: per object id, or per class for `class:` keys.
pub fn models_file(gaussians: &BTreeMap<(String, String), RunningGaussian>) -> ModelsFile {
    let mut file = ModelsFile::default();
    for ((key, primitive), g) in gaussians {
        let spec = GaussianSpec {
            mean: g.mean(),
            std: None,
            covariance: Some(g.covariance()),
            samples: g.count(),
        };
        let table = match key.strip_prefix("class:") {
            Some(class) => file.classes.entry(class.to_string()).or_default(),
            None => file.objects.entry(key.clone()).or_default(),
        };
        table.insert(primitive.clone(), spec);
    }
    file
}

/// One object alone on the table, in a world of its own on the bridge.
struct LearningWorld {
    id: String,
    object: String,
    centre: [f64; 2],
}

impl LearningWorld {
    async fn create(
        bridge: &mut BridgeClient<Channel>,
        scenario: &Scenario,
        o: &ObjectSpec,
        sim: &v1::SimSettings,
    ) -> anyhow::Result<Self> {
        let t = scenario.table;
        let centre = [(t.x_min + t.x_max) / 2.0, (t.y_min + t.y_max) / 2.0];
        let mut alone = scenario.clone();
        alone.objects = vec![ObjectSpec {
            pose: PoseSpec {
                x: centre[0],
                y: centre[1],
                theta: o.pose.theta,
            },
            ..(*o).clone()
        }];
        let reply = bridge
            .create_world(v1::CreateWorldRequest {
                scene: Some(alone.scene(None)),
                settings: Some(*sim),
            })
            .await?
            .into_inner();
        Ok(LearningWorld {
            id: reply.world_id,
            object: o.id.clone(),
            centre,
        })
    }

    /// Applies `p` and returns the observed displacement in the object's frame; resets the
    /// world first if the object has wandered.
    async fn push(
        &mut self,
        bridge: &mut BridgeClient<Channel>,
        p: Primitive,
        recentre_after: f64,
    ) -> anyhow::Result<[f64; 3]> {
        let outcome = bridge
            .apply_primitive(v1::ApplyPrimitiveRequest {
                world_id: self.id.clone(),
                object_id: self.object.clone(),
                primitive: taskspace_proto::models::primitive_to(p) as i32,
                distance: None,
            })
            .await?
            .into_inner();
        let d = outcome
            .displacement
            .ok_or_else(|| anyhow::anyhow!("the bridge reported no displacement"))?;
        let here = outcome
            .observation
            .as_ref()
            .and_then(|o| o.objects.iter().find(|x| x.id == self.object));
        let wandered = here.is_none_or(|x| {
            !x.on_table
                || x.pose.is_none_or(|p| {
                    (p.x - self.centre[0]).hypot(p.y - self.centre[1]) > recentre_after
                })
        });
        if wandered {
            bridge
                .reset_world(v1::ResetWorldRequest {
                    world_id: self.id.clone(),
                    scene: None,
                    seed: None,
                })
                .await?;
        }
        Ok([d.dx, d.dy, d.dtheta])
    }

    async fn close(self, bridge: &mut BridgeClient<Channel>) {
        let _ = bridge
            .close_world(v1::CloseWorldRequest { world_id: self.id })
            .await;
    }
}
