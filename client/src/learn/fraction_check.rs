//! The fractional-push contract checked against the bridge. A plan's step may push for a
//! fraction f of its primitive's full length, predicted as f × the learned mean (the proto's
//! `Step.fraction`); here each learned (object, primitive) is pushed at a few fractions and the
//! observed mean displacement compared with that prediction.

use super::{LearnSettings, LearningWorld, key_of};
use crate::scenario::{ModelsFile, ObjectSpec, Scenario};
use crate::transport::Conn as Channel;
use taskspace_core::Primitive;
use taskspace_proto::v1::bridge_client::BridgeClient;

/// The fractions checked.
pub const FRACTIONS: [f64; 3] = [0.25, 0.5, 0.75];

/// Pushes per (object, primitive, fraction); their mean is compared with the prediction.
pub const PUSHES: usize = 3;

/// One (object, primitive, fraction): what f × the mean predicts and what the bridge did.
#[derive(Clone, Debug)]
pub struct FractionSample {
    /// The object pushed.
    pub object: String,
    /// The primitive.
    pub primitive: Primitive,
    /// The share of the full push asked for.
    pub fraction: f64,
    /// f × the learned mean (dx, dy, dθ) in the object's frame.
    pub predicted: [f64; 3],
    /// The mean of the observed displacements.
    pub observed: [f64; 3],
}

impl FractionSample {
    /// Translation error (m).
    pub fn position_error(&self) -> f64 {
        (self.observed[0] - self.predicted[0]).hypot(self.observed[1] - self.predicted[1])
    }

    /// Turn error (rad).
    pub fn turn_error(&self) -> f64 {
        (self.observed[2] - self.predicted[2]).abs()
    }
}

/// Every checked (object, primitive, fraction).
#[derive(Clone, Debug, Default)]
pub struct FractionCheck {
    /// Every fractional push made, with what it did.
    pub samples: Vec<FractionSample>,
}

impl FractionCheck {
    fn quantile(&self, q: f64, f: impl Fn(&FractionSample) -> f64) -> f64 {
        let mut v: Vec<f64> = self.samples.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        v.get(((v.len() as f64 - 1.0) * q).round() as usize)
            .copied()
            .unwrap_or(f64::NAN)
    }

    /// One line: the median and worst errors in mm and degrees.
    pub fn summary(&self) -> String {
        format!(
            "fraction rule (f × mean at f = {FRACTIONS:?}, {PUSHES} pushes each, {} checks): \
             error median {:.1} mm / {:.1}°, worst {:.1} mm / {:.1}°",
            self.samples.len(),
            1e3 * self.quantile(0.5, FractionSample::position_error),
            self.quantile(0.5, FractionSample::turn_error).to_degrees(),
            1e3 * self.quantile(1.0, FractionSample::position_error),
            self.quantile(1.0, FractionSample::turn_error).to_degrees(),
        )
    }
}

/// Pushes every movable object of `scenario` with every primitive at each of [`FRACTIONS`] of
/// `push_distance`, alone in a world of its own as learning does, and compares with `models`.
pub async fn check_fractions(
    bridge: &mut BridgeClient<Channel>,
    scenario: &Scenario,
    models: &ModelsFile,
    settings: &LearnSettings,
    push_distance: f64,
) -> anyhow::Result<FractionCheck> {
    let mut check = FractionCheck::default();
    for o in scenario.objects.iter().filter(|o| o.movable) {
        let mut world = LearningWorld::new(scenario, o, settings);
        for p in Primitive::ALL {
            let Some(mean) = mean_of(models, o, settings.share_class, p) else {
                continue;
            };
            for fraction in FRACTIONS {
                let mut sum = [0.0; 3];
                for _ in 0..PUSHES {
                    let d = world
                        .push(
                            bridge,
                            p,
                            Some(fraction * push_distance),
                            settings.recentre_after,
                        )
                        .await?;
                    (0..3).for_each(|k| sum[k] += d[k] / PUSHES as f64);
                }
                check.samples.push(FractionSample {
                    object: o.id.clone(),
                    primitive: p,
                    fraction,
                    predicted: mean.map(|m| m * fraction),
                    observed: sum,
                });
            }
        }
        world.close(bridge).await;
    }
    Ok(check)
}

fn mean_of(
    models: &ModelsFile,
    o: &ObjectSpec,
    share_class: bool,
    p: Primitive,
) -> Option<[f64; 3]> {
    let key = key_of(o, share_class);
    let table = match key.strip_prefix("class:") {
        Some(class) => models.classes.get(class),
        None => models.objects.get(&key),
    }?;
    table.get(p.name()).map(|g| g.mean)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(err: [f64; 3]) -> FractionSample {
        FractionSample {
            object: "a".into(),
            primitive: Primitive::PushPosX,
            fraction: 0.5,
            predicted: [0.02, 0.0, 0.0],
            observed: [0.02 + err[0], err[1], err[2]],
        }
    }

    #[test]
    fn the_summary_gives_median_and_worst() {
        let check = FractionCheck {
            samples: vec![
                sample([0.001, 0.0, 0.01]),
                sample([0.003, 0.004, 0.0]),
                sample([0.0, 0.002, 0.02]),
            ],
        };
        let s = check.summary();
        assert!(s.contains("median 2.0 mm / 0.6°"), "{s}");
        assert!(s.contains("worst 5.0 mm / 1.1°"), "{s}");
    }
}
