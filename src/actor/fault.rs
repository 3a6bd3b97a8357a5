//! What the runtime reports about failing actors: a step failed and the
//! actor restarts, it restarted, it failed for good, or one of its inputs
//! went stale. The executors hand each [`ActorFault`] to the control hook
//! (the supervisor), which fails the modality on [`ActorFault::Failed`] and
//! [`ActorFault::StaleInput`].

use serde::{Deserialize, Serialize};

/// One fault event.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ActorFault {
    /// A step (or a start) failed; the actor was stopped and restarts after `delay_ms`.
    Restarting { actor: String, error: String, restart: u32, delay_ms: u64 },
    /// The actor was re-created and started again (restart number `restart` since its start).
    Restarted { actor: String, restart: u32 },
    /// The actor failed and is not restarted (policy `never`, or `restarts` restarts used up).
    Failed { actor: String, error: String, restarts: u32 },
    /// `datum`, an input of `actor`, has not been updated for `age_ms`.
    StaleInput { actor: String, datum: String, age_ms: u64 },
}

impl ActorFault {
    /// The actor concerned.
    pub fn actor(&self) -> &str {
        match self {
            ActorFault::Restarting { actor, .. }
            | ActorFault::Restarted { actor, .. }
            | ActorFault::Failed { actor, .. }
            | ActorFault::StaleInput { actor, .. } => actor,
        }
    }

    /// Whether the actor's modality fails with it.
    pub fn fails_modality(&self) -> bool {
        matches!(self, ActorFault::Failed { .. } | ActorFault::StaleInput { .. })
    }
}

impl std::fmt::Display for ActorFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ActorFault::Restarting { actor, error, restart, delay_ms } => {
                write!(f, "actor \"{actor}\" failed ({error}); restart {restart} in {delay_ms} ms")
            }
            ActorFault::Restarted { actor, restart } => write!(f, "actor \"{actor}\" restarted (restart {restart})"),
            ActorFault::Failed { actor, error, restarts: 0 } => write!(f, "actor \"{actor}\" failed: {error}"),
            ActorFault::Failed { actor, error, restarts } => {
                write!(f, "actor \"{actor}\" failed after {restarts} restart(s): {error}")
            }
            ActorFault::StaleInput { actor, datum, age_ms } => {
                write!(f, "input \"{datum}\" of actor \"{actor}\" stale for {age_ms} ms")
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_serialize_with_their_kind_and_say_what_failed() {
        let f = ActorFault::StaleInput { actor: "nd".into(), datum: "pose".into(), age_ms: 612 };
        let v = serde_json::to_value(&f).unwrap();
        assert_eq!((v["kind"].as_str(), v["age_ms"].as_u64()), (Some("stale_input"), Some(612)));
        assert!(f.fails_modality());
        let g = ActorFault::Failed { actor: "nd".into(), error: "boom".into(), restarts: 3 };
        assert_eq!(g.to_string(), "actor \"nd\" failed after 3 restart(s): boom");
        assert!(!ActorFault::Restarted { actor: "nd".into(), restart: 1 }.fails_modality());
    }
}
