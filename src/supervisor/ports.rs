//! The supervisor's own bus ports: what it reads of the robot and the goal
//! it publishes.

use crate::bus::{Bus, Publisher, Subscriber};
use crate::data::{Bumper, Goal, GroundTruth, LaserScan, PoseEstimate, Waypoints};
use crate::error::Result;

pub struct SupervisorPorts {
    pub pose: Subscriber<PoseEstimate>,
    pub bumper: Subscriber<Bumper>,
    pub scan: Subscriber<LaserScan>,
    pub waypoints: Subscriber<Waypoints>,
    /// For scoring and plots only: never an input to a decision.
    pub truth: Subscriber<GroundTruth>,
    pub goal: Publisher<Goal>,
}

impl SupervisorPorts {
    pub fn open(bus: &Bus) -> Result<Self> {
        Ok(Self {
            pose: bus.subscriber()?,
            bumper: bus.subscriber()?,
            scan: bus.subscriber()?,
            waypoints: bus.subscriber()?,
            truth: bus.subscriber()?,
            goal: bus.publisher()?,
        })
    }

    /// Reads what arrived since the last control step.
    pub fn refresh(&mut self) -> Result<()> {
        self.pose.refresh()?;
        self.bumper.refresh()?;
        self.scan.refresh()?;
        self.waypoints.refresh()?;
        self.truth.refresh()?;
        Ok(())
    }
}
