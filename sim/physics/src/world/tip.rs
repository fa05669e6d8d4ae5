//! The end-effector: a kinematic ball with its own friction, lowered at a tip path's first
//! waypoint, moved along it, lifted clear of every object and parked high above the table.

use rapier3d::prelude::*;

use super::World;
use super::bound::StepBound;
use super::build::{G_BODY, G_TIP};
use super::units::{len, v3};
use crate::error::Result;
use crate::scene::WorldSettings;
use crate::tip_path::TipPath;

/// Lifting speed of the tip after a push, meters per second.
const LIFT_SPEED: f64 = 0.2;
/// Where the tip waits between pushes, high above the table, meters.
const PARK_HEIGHT: f64 = 1.0;

/// Gives every contact of the tip the tip's own friction coefficient.
pub(super) struct TipFriction {
    pub(super) mu: Real,
}

impl PhysicsHooks for TipFriction {
    fn modify_solver_contacts(&self, context: &mut ContactModificationContext) {
        if let Some(m) = context.rigid_mut() {
            *m.friction = self.mu;
        }
    }
}

/// The tip: a kinematic ball, parked high above the table's centre with its collider off.
pub(super) fn add_tip(
    physics: &mut PhysicsWorld,
    settings: &WorldSettings,
    [cx, cy]: [f64; 2],
) -> (RigidBodyHandle, ColliderHandle) {
    let tip = physics.insert_body(
        RigidBodyBuilder::kinematic_position_based()
            .translation(v3(cx, cy, PARK_HEIGHT))
            .ccd_enabled(false),
    );
    let tip_collider = physics.insert_collider(
        ColliderBuilder::ball(len(settings.pusher_radius))
            .density(0.0)
            .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS)
            .collision_groups(InteractionGroups::new(
                G_TIP,
                G_BODY,
                InteractionTestMode::And,
            )),
        Some(tip),
    );
    if let Some(c) = physics.colliders.get_mut(tip_collider) {
        c.set_enabled(false);
    }
    (tip, tip_collider)
}

impl World {
    /// The tip's height when a path names none: the pusher's radius, or half the lowest
    /// movable object's height if that is lower.
    fn default_tip_height(&self) -> f64 {
        let lowest = self
            .scene
            .objects
            .iter()
            .zip(&self.bodies)
            .filter(|(o, _)| o.movable)
            .map(|(_, b)| b.height)
            .fold(f64::INFINITY, f64::min);
        self.settings.pusher_radius.min(lowest / 2.0)
    }

    /// Turns the tip's collider off and parks it high above where it is.
    pub(super) fn park_tip(&mut self) {
        if let Some(c) = self.physics.colliders.get_mut(self.tip_collider) {
            c.set_enabled(false);
        }
        let at = self.physics.bodies[self.tip].translation();
        let (x, y) = (at.x, at.y);
        self.set_tip(Vector::new(x, y, len(PARK_HEIGHT)), true);
    }

    /// Moves the tip to `p` (engine units) at the next step, or puts it there now (`teleport`).
    fn set_tip(&mut self, p: Vector, teleport: bool) {
        if let Some(b) = self.physics.bodies.get_mut(self.tip) {
            if teleport {
                b.set_translation(p, true);
            }
            b.set_next_kinematic_translation(p);
        }
    }

    /// Lowers the tip at the path's start, runs it along the path one step at a time, lifts it
    /// clear of the tallest object and parks it (`t0`: the simulated time the push began).
    pub(super) fn run_tip_path(
        &mut self,
        path: &TipPath,
        bound: &StepBound,
        t0: f64,
    ) -> Result<()> {
        let z = path.height.unwrap_or_else(|| self.default_tip_height());
        let start = path.position_at(0.0);
        self.set_tip(v3(start[0], start[1], z), true);
        if let Some(c) = self.physics.colliders.get_mut(self.tip_collider) {
            c.set_enabled(true);
        }
        let dt = self.settings.dt;
        let steps = (path.duration() / dt).ceil() as usize;
        for k in 1..=steps {
            let p = path.position_at(k as f64 * dt);
            self.set_tip(v3(p[0], p[1], z), false);
            self.step(bound, t0)?;
        }
        // Lift straight up until clear of the tallest object, then park.
        let top = self.bodies.iter().map(|b| b.height).fold(0.0, f64::max)
            + self.settings.pusher_radius
            + 0.005;
        let end = path.position_at(path.duration());
        let mut h = z;
        while h < top {
            h = (h + LIFT_SPEED * dt).min(top);
            self.set_tip(v3(end[0], end[1], h), false);
            self.step(bound, t0)?;
        }
        if let Some(c) = self.physics.colliders.get_mut(self.tip_collider) {
            c.set_enabled(false);
        }
        self.set_tip(v3(end[0], end[1], PARK_HEIGHT), true);
        Ok(())
    }
}
