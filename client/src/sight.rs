//! How the loop and the learner see the world: the bridge's poses (`--observe poses`), or the
//! overhead camera's picture read by perception (`--observe camera`), as the paper's robot
//! did — "a simple threshold-based segmentation scheme with an overhead camera" (Sect. IV).

use crate::scenario::{ObjectSpec, Pose};
use crate::transport::Conn;
use anyhow::Context;
use std::collections::BTreeMap;
use taskspace_core::pose::wrap_angle;
use taskspace_domain::Frame;
use taskspace_perception::{Known, Perception, Seen, perceive};
use taskspace_proto::v1;
use taskspace_proto::v1::bridge_client::BridgeClient;

/// What the loop and the learner read the world's state from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Sight {
    /// The bridge's observed poses (exact poses plus its configured noise).
    #[default]
    Poses,
    /// The bridge's overhead camera picture (`Bridge.Capture`), segmented by
    /// `taskspace-perception`; poses the camera cannot read are held where last seen.
    Camera,
}

/// The camera's last picture and what perception made of it: drawn in the report.
#[derive(Clone, Debug)]
pub struct Snapshot {
    /// The picture.
    pub frame: Frame,
    /// Its reading.
    pub perception: Perception,
}

/// One look at the world.
#[derive(Clone, Debug, Default)]
pub struct Look {
    /// Every object's pose as seen (held where last seen when the camera could not read it).
    pub poses: BTreeMap<String, Pose>,
    /// A movable object no longer on the table (the bridge's flag, or the camera lost it).
    pub lost: Option<String>,
    /// Objects the camera saw only inside a blob it could not split (their poses are held).
    pub ambiguous: Vec<String>,
}

/// What the camera has seen over a run.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CameraTally {
    /// Pictures read.
    pub frames: usize,
    /// Pictures in which at least one object was ambiguous.
    pub ambiguous_frames: usize,
    /// Object readings held at their last pose (ambiguous or missing).
    pub held: usize,
}

/// The reader of the world: the bridge's poses, or the camera and perception with each
/// object's last-seen pose as the prior for identity and heading.
pub struct Eyes {
    sight: Sight,
    pixel_size: Option<f64>,
    known: Vec<Known>,
    last: Option<Snapshot>,
    tally: CameraTally,
}

impl Eyes {
    /// Eyes on `objects`, starting from the poses they are known to start at (the scene the
    /// world was made from); `pixel_size` for the camera (`None`: the bridge's default, 2 mm).
    pub fn new(sight: Sight, objects: &[ObjectSpec], pixel_size: Option<f64>) -> Self {
        let known = objects
            .iter()
            .map(|o| Known {
                id: o.id.clone(),
                class: o.class.clone(),
                shape: o.shape.clone(),
                prior: o.pose,
                movable: o.movable,
            })
            .collect();
        Eyes {
            sight,
            pixel_size,
            known,
            last: None,
            tally: CameraTally::default(),
        }
    }

    /// Which way these eyes read the world.
    pub fn sight(&self) -> Sight {
        self.sight
    }

    /// The camera's last picture and its reading (none with `--observe poses`).
    pub fn last(&self) -> Option<&Snapshot> {
        self.last.as_ref()
    }

    /// What the camera has seen so far.
    pub fn tally(&self) -> &CameraTally {
        &self.tally
    }

    /// The pose object `id` was last seen at (with `--observe poses`, where it started).
    pub fn prior(&self, id: &str) -> Option<Pose> {
        self.known.iter().find(|k| k.id == id).map(|k| k.prior)
    }

    /// Takes `pose` for where object `id` is, as the camera's prior for the next picture: what
    /// the loop believes of an object the camera could not read (the pushed one's predicted
    /// pose).
    pub fn assume(&mut self, id: &str, pose: Pose) {
        if let Some(k) = self.known.iter_mut().find(|k| k.id == id) {
            k.prior = pose;
        }
    }

    /// Resets every prior to these poses (a world reset puts the objects back).
    pub fn reset_to(&mut self, poses: &BTreeMap<String, Pose>) {
        for k in &mut self.known {
            if let Some(p) = poses.get(&k.id) {
                k.prior = *p;
            }
        }
    }

    /// Looks at world `world` after the bridge answered with `observation`: its poses, or a
    /// fresh picture read by perception.
    pub async fn look(
        &mut self,
        bridge: &mut BridgeClient<Conn>,
        world: &str,
        observation: &v1::Observation,
    ) -> anyhow::Result<Look> {
        match self.sight {
            Sight::Poses => Ok(look_at_poses(observation)),
            Sight::Camera => {
                let frame = bridge
                    .capture(v1::CaptureRequest {
                        world_id: world.to_string(),
                        pixel_size: self.pixel_size,
                    })
                    .await
                    .context("Bridge.Capture")?
                    .into_inner();
                let frame = taskspace_proto::frame::frame_from(frame)
                    .map_err(|e| anyhow::anyhow!("the bridge's camera frame: {e}"))?;
                self.read(frame)
            }
        }
    }

    /// Reads one picture: each object's pose, held where last seen when it is ambiguous.
    pub fn read(&mut self, frame: Frame) -> anyhow::Result<Look> {
        let perception = perceive(&frame, &self.known).context("perceiving the camera frame")?;
        let mut look = Look::default();
        for (k, p) in self.known.iter_mut().zip(&perception.objects) {
            match p.seen {
                Seen::At(pose) => {
                    k.prior = Pose::new(pose.x, pose.y, wrap_angle(pose.theta));
                }
                Seen::Ambiguous => {
                    look.ambiguous.push(k.id.clone());
                    self.tally.held += 1;
                }
                Seen::Missing => {
                    self.tally.held += 1;
                    if k.movable && look.lost.is_none() {
                        look.lost = Some(k.id.clone());
                    }
                }
            }
            look.poses.insert(k.id.clone(), k.prior);
        }
        self.tally.frames += 1;
        self.tally.ambiguous_frames += usize::from(!look.ambiguous.is_empty());
        self.last = Some(Snapshot { frame, perception });
        Ok(look)
    }
}

/// The bridge's poses, and the first movable object it reports off the table.
fn look_at_poses(o: &v1::Observation) -> Look {
    let poses = o
        .objects
        .iter()
        .filter_map(|x| x.pose.map(|p| (x.id.clone(), Pose::new(p.x, p.y, p.theta))))
        .collect();
    Look {
        poses,
        lost: o.objects.iter().find(|x| !x.on_table).map(|x| x.id.clone()),
        ambiguous: Vec::new(),
    }
}

/// The sim's true poses of world `world` (`Observe` with `ground_truth`): `None` from a bridge
/// without ground truth (a real robot's answers UNIMPLEMENTED).
pub async fn true_poses(
    bridge: &mut BridgeClient<Conn>,
    world: &str,
) -> anyhow::Result<Option<BTreeMap<String, Pose>>> {
    match bridge
        .observe(v1::ObserveRequest {
            world_id: world.to_string(),
            ground_truth: true,
        })
        .await
    {
        Ok(o) => Ok(Some(look_at_poses(&o.into_inner()).poses)),
        Err(s) if s.code() == tonic::Code::Unimplemented => Ok(None),
        Err(s) => Err(anyhow::Error::from(s).context("Bridge.Observe (ground truth)")),
    }
}
