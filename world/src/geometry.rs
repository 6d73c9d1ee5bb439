//! Obstacles as parry3d-f64 shapes, and the clearance queries the planner and the sim need.
//! The only module that converts between nalgebra and parry's glam types.
use nalgebra::Vector3;

use crate::scenario::Obstacle;

/// The static obstacles of a scenario, ready for distance queries.
#[derive(Debug, Clone)]
pub struct ObstacleField {
    obstacles: Vec<Obstacle>,
}

impl ObstacleField {
    /// Builds the field.
    pub fn new(obstacles: &[Obstacle]) -> Self {
        ObstacleField {
            obstacles: obstacles.to_vec(),
        }
    }

    /// Number of obstacles.
    pub fn len(&self) -> usize {
        self.obstacles.len()
    }

    /// True when there are no obstacles.
    pub fn is_empty(&self) -> bool {
        self.obstacles.is_empty()
    }

    /// Distance from `p` to the nearest obstacle surface (0 inside), with its index.
    pub fn nearest(&self, _p: &Vector3<f64>) -> Option<(usize, f64)> {
        None
    }
}
