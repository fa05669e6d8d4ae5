//! A general push: the tip's planar path as timed waypoints, e.g. a recorded real push.

use serde::{Deserialize, Serialize};

use crate::error::{PhysicsError, Result};

/// The fastest tip motion accepted between two waypoints, meters per second.
pub const MAX_TIP_SPEED: f64 = 2.0;

/// A planar point of the tip's path at a time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TipWaypoint {
    /// Seconds from the start of the push.
    pub t: f64,
    /// x in the table frame, meters.
    pub x: f64,
    /// y in the table frame, meters.
    pub y: f64,
}

/// The tip's path: lowered at the first waypoint, moved linearly between waypoints at their
/// times, then lifted at the last one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TipPath {
    /// Waypoints with strictly increasing, non-negative times.
    pub waypoints: Vec<TipWaypoint>,
    /// Height of the ball's centre above the table, meters; `None` lets the world choose
    /// (the ball radius, or half the lowest movable object's height if lower).
    pub height: Option<f64>,
}

impl TipPath {
    /// A straight path from `start` to `end` at constant `speed`, starting at time 0.
    pub fn straight(start: [f64; 2], end: [f64; 2], speed: f64) -> Self {
        let len = (end[0] - start[0]).hypot(end[1] - start[1]);
        Self {
            waypoints: vec![
                TipWaypoint {
                    t: 0.0,
                    x: start[0],
                    y: start[1],
                },
                TipWaypoint {
                    t: len / speed,
                    x: end[0],
                    y: end[1],
                },
            ],
            height: None,
        }
    }

    /// Checks: at least one waypoint, finite values, non-negative strictly increasing times,
    /// no segment faster than [`MAX_TIP_SPEED`], a positive height if given.
    pub fn validate(&self) -> Result<()> {
        if self.waypoints.is_empty() {
            return Err(PhysicsError::invalid("waypoints", "must not be empty"));
        }
        for (i, w) in self.waypoints.iter().enumerate() {
            for (name, v) in [("t", w.t), ("x", w.x), ("y", w.y)] {
                if !v.is_finite() {
                    return Err(PhysicsError::invalid(
                        format!("waypoints[{i}].{name}"),
                        format!("must be finite, got {v}"),
                    ));
                }
            }
            if w.t < 0.0 {
                return Err(PhysicsError::invalid(
                    format!("waypoints[{i}].t"),
                    format!("must be non-negative, got {}", w.t),
                ));
            }
            if i > 0 {
                let p = self.waypoints[i - 1];
                if w.t <= p.t {
                    return Err(PhysicsError::invalid(
                        format!("waypoints[{i}].t"),
                        format!("must exceed the previous time {}, got {}", p.t, w.t),
                    ));
                }
                let v = (w.x - p.x).hypot(w.y - p.y) / (w.t - p.t);
                if v > MAX_TIP_SPEED {
                    return Err(PhysicsError::invalid(
                        format!("waypoints[{i}]"),
                        format!("implies a tip speed of {v:.3} m/s, more than {MAX_TIP_SPEED}"),
                    ));
                }
            }
        }
        if let Some(h) = self.height
            && !(h.is_finite() && h > 0.0)
        {
            return Err(PhysicsError::invalid(
                "height",
                format!("must be positive, got {h}"),
            ));
        }
        Ok(())
    }

    /// Time of the last waypoint.
    pub fn duration(&self) -> f64 {
        self.waypoints.last().map_or(0.0, |w| w.t)
    }

    /// The tip's planar position at time `t`: held at the first waypoint before it and at the
    /// last after it, linear in between.
    pub fn position_at(&self, t: f64) -> [f64; 2] {
        let w = &self.waypoints;
        let first = w[0];
        if t <= first.t {
            return [first.x, first.y];
        }
        let k = w.partition_point(|p| p.t <= t);
        if k >= w.len() {
            let last = w[w.len() - 1];
            return [last.x, last.y];
        }
        let (a, b) = (w[k - 1], w[k]);
        let s = (t - a.t) / (b.t - a.t);
        [a.x + s * (b.x - a.x), a.y + s * (b.y - a.y)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path() -> TipPath {
        TipPath {
            waypoints: vec![
                TipWaypoint {
                    t: 0.5,
                    x: 0.0,
                    y: 0.0,
                },
                TipWaypoint {
                    t: 1.5,
                    x: 0.1,
                    y: 0.0,
                },
                TipWaypoint {
                    t: 2.5,
                    x: 0.1,
                    y: 0.1,
                },
            ],
            height: None,
        }
    }

    #[test]
    fn interpolates_and_holds_at_the_ends() {
        let p = path();
        assert_eq!(p.position_at(0.0), [0.0, 0.0]);
        let m = p.position_at(1.0);
        assert!((m[0] - 0.05).abs() < 1e-12 && m[1] == 0.0);
        let m = p.position_at(2.0);
        assert!((m[0] - 0.1).abs() < 1e-12 && (m[1] - 0.05).abs() < 1e-12);
        assert_eq!(p.position_at(9.0), [0.1, 0.1]);
        assert_eq!(p.duration(), 2.5);
    }

    #[test]
    fn rejects_bad_paths_naming_the_field() {
        let mut p = path();
        p.validate().unwrap();
        p.waypoints[1].x = f64::NAN;
        assert!(
            p.validate()
                .unwrap_err()
                .to_string()
                .starts_with("waypoints[1].x")
        );
        let mut p = path();
        p.waypoints[2].t = 1.0;
        assert!(
            p.validate()
                .unwrap_err()
                .to_string()
                .starts_with("waypoints[2].t")
        );
        let mut p = path();
        p.waypoints[1].x = 100.0;
        assert!(p.validate().unwrap_err().to_string().contains("tip speed"));
        assert!(
            TipPath {
                waypoints: vec![],
                height: None
            }
            .validate()
            .is_err()
        );
    }
}
