//! The table every footprint must stay on (Eq. 4).

use serde::{Deserialize, Serialize};

/// The table's rectangle in its own frame (m); its top surface is at height 0.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Table {
    /// Left edge.
    pub x_min: f64,
    /// Right edge.
    pub x_max: f64,
    /// Edge nearest the robot.
    pub y_min: f64,
    /// Far edge.
    pub y_max: f64,
}

impl Table {
    /// The table's centre: the default target of the distance and centroid terms (Eq. 5).
    pub fn centre(&self) -> [f64; 2] {
        [
            (self.x_min + self.x_max) / 2.0,
            (self.y_min + self.y_max) / 2.0,
        ]
    }

    /// True when the point `(x, y)` lies on the table's rectangle.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.x_min && x <= self.x_max && y >= self.y_min && y <= self.y_max
    }

    /// True when a bounding box `[x_min, x_max, y_min, y_max]` lies wholly on the table.
    pub fn holds(&self, aabb: &[f64; 4]) -> bool {
        aabb[0] >= self.x_min
            && aabb[1] <= self.x_max
            && aabb[2] >= self.y_min
            && aabb[3] <= self.y_max
    }

    /// The shift `[dx, dy]` that brings a bounding box back onto the table (zero when it is
    /// already on it); `None` when the box is larger than the table.
    pub fn shift_onto(&self, aabb: &[f64; 4]) -> Option<[f64; 2]> {
        if aabb[1] - aabb[0] > self.x_max - self.x_min
            || aabb[3] - aabb[2] > self.y_max - self.y_min
        {
            return None;
        }
        let dx = (self.x_min - aabb[0]).max(0.0) + (self.x_max - aabb[1]).min(0.0);
        let dy = (self.y_min - aabb[2]).max(0.0) + (self.y_max - aabb[3]).min(0.0);
        Some([dx, dy])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: Table = Table {
        x_min: 0.0,
        x_max: 1.0,
        y_min: 0.0,
        y_max: 0.5,
    };

    #[test]
    fn holds_and_shifts() {
        assert!(T.holds(&[0.1, 0.2, 0.1, 0.2]));
        assert!(!T.holds(&[-0.01, 0.2, 0.1, 0.2]));
        let [dx, dy] = T.shift_onto(&[-0.1, 0.1, 0.45, 0.55]).unwrap();
        assert!((dx - 0.1).abs() < 1e-12 && (dy + 0.05).abs() < 1e-12);
        assert_eq!(T.shift_onto(&[0.0, 2.0, 0.0, 0.1]), None);
        assert_eq!(T.centre(), [0.5, 0.25]);
    }
}
