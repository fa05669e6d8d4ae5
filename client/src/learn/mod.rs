//! LEARN_MODEL (Fig. 2): for every movable object and every primitive, push, observe the
//! displacement in the object frame, and update a running Gaussian until its mean is known.
//!
//! Each object is learned in a world of its own on the bridge, alone at the table's centre, so
//! pushes never touch other objects; when it has drifted more than `recentre_after` from the
//! centre (or left the table), the world is reset through the bridge (`ResetWorld`). Every
//! sample is appended to the sample log as it arrives; an interrupted learn resumes from it.
//!
//! The bridge may restart mid-learn: a push that fails because the bridge is down or forgot the
//! world (`UNAVAILABLE`, `NOT_FOUND` for the world) is retried with exponential backoff after
//! recreating the world; no sample is logged for a push whose answer did not arrive, so every
//! logged sample is one the bridge reported, and none is lost.

pub mod fraction_check;
pub mod samples;
pub mod stopping;
pub mod welford;

use crate::scenario::{GaussianSpec, ModelsFile, ObjectSpec, Pose, Scenario};
use crate::sight::{Eyes, Sight};
use crate::transport::{Backoff, Conn as Channel, retryable};
use indicatif::ProgressBar;
use samples::{LogScene, Sample, SampleLog};
use std::collections::BTreeMap;
use std::path::Path;
use stopping::StoppingRule;
use taskspace_core::Primitive;
use taskspace_proto::v1;
use taskspace_proto::v1::bridge_client::BridgeClient;
use tonic::Code;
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
    /// What each push's displacement is read from: the bridge's poses (its `displacement`), or
    /// the camera's pictures before and after, as the paper's robot observed it.
    pub sight: Sight,
    /// The camera's pixel, m (`None`: the bridge's default).
    pub pixel_size: Option<f64>,
}

impl Default for LearnSettings {
    fn default() -> Self {
        LearnSettings {
            rule: StoppingRule::default(),
            share_class: false,
            recentre_after: 0.1,
            sim: v1::SimSettings::default(),
            sight: Sight::Poses,
            pixel_size: None,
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
    /// Times a world was recreated because the bridge had restarted or was unreachable.
    pub reconnects: usize,
}

/// The key of an object's model.
fn key_of(o: &ObjectSpec, share_class: bool) -> String {
    key_for(&o.id, &o.class, share_class)
}

/// The key of the model of object `id` of class `class`.
fn key_for(id: &str, class: &str, share_class: bool) -> String {
    if share_class {
        format!("class:{class}")
    } else {
        id.to_string()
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
    let scene = LogScene::of(scenario);
    let (mut log, old) = SampleLog::open(log_path, &scene)?;
    let resumed = old.len();
    let mut gaussians = resumed_gaussians(&old, &scene, settings.share_class);
    let movable: Vec<&ObjectSpec> = scenario.objects.iter().filter(|o| o.movable).collect();
    let total = movable.len() as u64 * 6 * settings.rule.max_samples;
    if let Some(b) = bar {
        b.set_length(total);
    }
    let mut pushes = 0;
    let mut reconnects = 0;
    for o in &movable {
        let key = key_of(o, settings.share_class);
        let mut world = LearningWorld::new(scenario, o, settings);
        for p in Primitive::ALL {
            let g = gaussians
                .entry((key.clone(), p.name().to_string()))
                .or_default();
            while !settings.rule.done(g) {
                let mut backoff = Backoff::default();
                let d = loop {
                    match world.push(bridge, p, None, settings.recentre_after).await {
                        Ok(d) => break d,
                        Err(status) if lost_bridge(&status) && backoff.wait().await => {
                            tracing::warn!(%status, object = %o.id, "bridge unreachable or restarted; recreating the world");
                            world.forget();
                            reconnects += 1;
                        }
                        Err(status) => {
                            return Err(anyhow::Error::from(status)
                                .context(format!("pushing {} with {p}", o.id)));
                        }
                    }
                };
                let sample = Sample {
                    key: key.clone(),
                    object: o.id.clone(),
                    primitive: p.name().into(),
                    displacement: d,
                };
                scene.check(&sample).map_err(|reason| {
                    anyhow::anyhow!("the bridge's answer to {p} on {}: {reason}", o.id)
                })?;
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
    let models = models_file(&gaussians);
    models.check_finite(&log_path.display().to_string())?;
    Ok(Learned {
        models,
        pushes,
        resumed,
        reconnects,
    })
}

/// The Gaussians of the samples read back from the log (each checked against `scene`), keyed
/// by this session's `share_class`: a sample is its object's, and its class's.
fn resumed_gaussians(
    old: &[Sample],
    scene: &LogScene,
    share_class: bool,
) -> BTreeMap<(String, String), RunningGaussian> {
    let mut gaussians: BTreeMap<(String, String), RunningGaussian> = BTreeMap::new();
    for s in old {
        let class = scene.class_of(&s.object).unwrap_or_default();
        gaussians
            .entry((key_for(&s.object, class, share_class), s.primitive.clone()))
            .or_default()
            .push(s.displacement);
    }
    gaussians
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

/// Whether a failed bridge call means the bridge went away (down, restarting, busy, or it
/// forgot our world because it restarted): recreate the world and retry.
fn lost_bridge(status: &tonic::Status) -> bool {
    retryable(status) || status.code() == Code::NotFound
}

/// One object alone on the table, in a world of its own on the bridge (created on first use,
/// and again after the bridge restarts).
struct LearningWorld {
    id: Option<String>,
    request: v1::CreateWorldRequest,
    object: String,
    centre: [f64; 2],
    /// The object's pose at the world's start (where a reset puts it back).
    start: Pose,
    /// How pushes are observed; with the camera, its last pose of the object is the push's
    /// start.
    eyes: Eyes,
}

impl LearningWorld {
    fn new(scenario: &Scenario, o: &ObjectSpec, settings: &LearnSettings) -> Self {
        let t = scenario.table;
        let centre = [(t.x_min + t.x_max) / 2.0, (t.y_min + t.y_max) / 2.0];
        let start = Pose::new(centre[0], centre[1], o.pose.theta);
        let mut alone = scenario.clone();
        alone.objects = vec![ObjectSpec {
            pose: start,
            ..(*o).clone()
        }];
        LearningWorld {
            id: None,
            eyes: Eyes::new(settings.sight, &alone.objects, settings.pixel_size),
            start,
            request: v1::CreateWorldRequest {
                scene: Some(alone.scene(None)),
                settings: Some(settings.sim),
            },
            object: o.id.clone(),
            centre,
        }
    }

    /// Drops the world id (the bridge lost it); the next push creates the world again.
    fn forget(&mut self) {
        self.id = None;
    }

    async fn id(&mut self, bridge: &mut BridgeClient<Channel>) -> Result<String, tonic::Status> {
        if let Some(id) = &self.id {
            return Ok(id.clone());
        }
        let reply = bridge
            .create_world(self.request.clone())
            .await?
            .into_inner();
        self.id = Some(reply.world_id.clone());
        self.eyes
            .reset_to(&BTreeMap::from([(self.object.clone(), self.start)]));
        self.look(
            bridge,
            &reply.world_id,
            &reply.observation.unwrap_or_default(),
        )
        .await?;
        Ok(reply.world_id)
    }

    /// The object's pose and whether it is on the table, as the eyes see it now.
    async fn look(
        &mut self,
        bridge: &mut BridgeClient<Channel>,
        id: &str,
        observation: &v1::Observation,
    ) -> Result<Option<(Pose, bool)>, tonic::Status> {
        let look = self
            .eyes
            .look(bridge, id, observation)
            .await
            .map_err(|e| tonic::Status::internal(format!("{e:#}")))?;
        let on_table = look.lost.as_deref() != Some(self.object.as_str());
        Ok(look.poses.get(&self.object).map(|p| (*p, on_table)))
    }

    /// The displacement of a push in the object's frame at its start (Eq. 8): the bridge's,
    /// or, with the camera, the change between the poses it saw before and after.
    fn displacement(
        &self,
        outcome: &v1::PushOutcome,
        before: Option<Pose>,
        after: Option<(Pose, bool)>,
    ) -> Result<[f64; 3], tonic::Status> {
        if self.eyes.sight() == Sight::Camera {
            let (Some(b), Some((a, true))) = (before, after) else {
                return Err(tonic::Status::internal(
                    "the camera lost the object during the push",
                ));
            };
            let d = b.displacement_to(&a);
            return Ok([d.dx, d.dy, d.dtheta]);
        }
        let d = outcome
            .displacement
            .ok_or_else(|| tonic::Status::internal("the bridge reported no displacement"))?;
        Ok([d.dx, d.dy, d.dtheta])
    }

    /// Applies `p` (for `distance`, or the world's push distance) and returns the observed
    /// displacement in the object's frame; then resets
    /// the world if the object has wandered (if that reset fails because the bridge went away,
    /// the sample still counts and the world is recreated before the next push).
    async fn push(
        &mut self,
        bridge: &mut BridgeClient<Channel>,
        p: Primitive,
        distance: Option<f64>,
        recentre_after: f64,
    ) -> Result<[f64; 3], tonic::Status> {
        let id = self.id(bridge).await?;
        let before = self.eyes.prior(&self.object);
        let outcome = bridge
            .apply_primitive(v1::ApplyPrimitiveRequest {
                world_id: id.clone(),
                object_id: self.object.clone(),
                primitive: taskspace_proto::models::primitive_to(p) as i32,
                distance,
            })
            .await?
            .into_inner();
        let empty = v1::Observation::default();
        let observation = outcome.observation.as_ref().unwrap_or(&empty);
        let here = self.look(bridge, &id, observation).await?;
        let d = self.displacement(&outcome, before, here)?;
        let wandered = here.is_none_or(|(p, on_table)| {
            !on_table || (p.x - self.centre[0]).hypot(p.y - self.centre[1]) > recentre_after
        });
        if wandered {
            let reset = bridge
                .reset_world(v1::ResetWorldRequest {
                    world_id: id.clone(),
                    scene: None,
                    seed: None,
                })
                .await;
            match reset {
                Ok(o) => {
                    self.eyes
                        .reset_to(&BTreeMap::from([(self.object.clone(), self.start)]));
                    self.look(bridge, &id, &o.into_inner()).await?;
                }
                Err(status) if lost_bridge(&status) => self.forget(),
                Err(status) => return Err(status),
            }
        }
        Ok(d)
    }

    async fn close(self, bridge: &mut BridgeClient<Channel>) {
        if let Some(world_id) = self.id {
            let _ = bridge.close_world(v1::CloseWorldRequest { world_id }).await;
        }
    }
}
