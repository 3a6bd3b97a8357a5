//! The supervisor: instantiates a modality's actor graph, publishes the
//! goal, switches modalities when its policy says so (starting and stopping
//! only the actors that differ), detects success and failure from the
//! robot's own signals, and recovers. [`SimRobot`] puts it together with
//! the simulator for `robel sim`, the experiments and the daemon.

mod decision_topic;
mod event_topic;
mod factory;
mod learning;
mod log;
mod navigation;
mod outcome;
mod policy;
mod ports;
mod robot;
mod route_distance;

pub use decision_topic::{
    decision_channel, decision_message, send_decision, Choice, DecisionMessage, DECISION_SCHEMA, DECISION_TOPIC,
};
pub use event_topic::{event_channel, send_events, EVENTS_TOPIC, EVENT_SCHEMA};
pub use factory::{DeviceSource, ProcessContext, RobotFactory};
pub use learning::{ChoiceCounts, ChosenBy, FailureEvent, LearningController, SigmaStore};
pub use log::{NavEvent, NavLog};
pub use navigation::NavigationHook;
pub use outcome::{FailureReason, Outcome, OutcomeConfig, OutcomeDetector};
pub use policy::{FixedModality, ModalityPolicy, Observation};
pub use ports::SupervisorPorts;
pub use robot::{load_modalities, world_path, ClockMode, NavResult, RobotSetup, SimRobot, SupervisorConfig};
pub use route_distance::GoalDistanceField;
