//! The world as an actor: each step advances the simulation to the clock's
//! time and publishes what a bumper driver and a motion-capture system would
//! (`bumper`, `ground_truth`).

use crate::actor::{SmFunction, StepIo};
use crate::error::Result;

use super::simulation::Simulation;

/// Steps a [`Simulation`] on the clock and publishes its bumper and ground truth.
pub struct WorldActor {
    sim: Simulation,
}

impl WorldActor {
    pub fn new(sim: Simulation) -> Self {
        Self { sim }
    }
}

impl SmFunction for WorldActor {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<()> {
        self.sim.step(io.now_ns());
        io.publish(self.sim.bumper());
        io.publish(self.sim.ground_truth());
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actor::MemoryIo;
    use crate::data::{GroundTruth, Pose};
    use crate::sim::World;

    #[test]
    fn publishes_the_state_at_the_clock_time() {
        let text = "name = \"box\"\n[[walls]]\npolyline = [[0, 0], [10, 0], [10, 10], [0, 10], [0, 0]]\n\
                    [[cells]]\nname = \"a\"\ncolour = \"open_area\"\npolygon = [[0, 0], [10, 0], [10, 10], [0, 10]]\n";
        let world = World::parse(std::path::Path::new("box.toml"), text).unwrap();
        let sim = Simulation::new(world, Pose::new(5.0, 5.0, 0.0), 1);
        let mut actor = WorldActor::new(sim);
        let mut io = MemoryIo::new();
        io.step(&mut actor, 250_000_000).unwrap();
        let gt = io.published::<GroundTruth>().unwrap();
        assert_eq!(gt.stamp_ns, 250_000_000);
        assert_eq!(gt.pose, Pose::new(5.0, 5.0, 0.0));
        assert_eq!(io.published::<crate::data::Bumper>().unwrap().contacts, 0);
    }
}
