//! The controller's choices as robel's own messages on `/robel/decision`:
//! each decision made when the robot enters a control state (s0, the
//! modality, why, S_g) and each recovery after a failure, written when made
//! to every recorder of the robot (an MCAP file, Foxglove's live view). The
//! control state and the modality are top-level strings, so Foxglove's
//! State Transitions and Raw Messages panels show them without set-up. The
//! schema is derived from [`DecisionMessage`].

use std::sync::OnceLock;

use schemars::JsonSchema;
use serde::Serialize;
use serde_json::Value;

use crate::control::{Decision, Recovery};
use crate::error::{Error, Result};
use crate::record::scene::SceneMessage;
use crate::record::SharedRecorder;

/// Topic of the controller's decisions and recoveries.
pub const DECISION_TOPIC: &str = "/robel/decision";
/// Schema name of a decision message.
pub const DECISION_SCHEMA: &str = "robel.Decision";

/// How a modality was chosen.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
#[serde(tag = "made_by", rename_all = "snake_case")]
pub enum Choice {
    /// The decision in the control state just entered ([`crate::control::decide`]).
    Decision(Decision),
    /// After a failure: the modality run from the parent state, or a global failure.
    Recovery(Recovery),
    /// The operator forced `modality` (robeld's `force`) over the controller's choice.
    Forced { modality: String, overridden: Box<Choice> },
}

impl Choice {
    /// The control state the choice was made in: s0 of a decision, the parent state of a recovery.
    pub fn state(&self) -> &str {
        match self {
            Choice::Decision(d) => &d.state,
            Choice::Recovery(Recovery::Retry { parent, .. } | Recovery::GlobalFailure { parent, .. }) => parent,
            Choice::Forced { overridden, .. } => overridden.state(),
        }
    }

    /// The modality chosen; empty for a global failure.
    pub fn modality(&self) -> &str {
        match self {
            Choice::Decision(d) => &d.modality,
            Choice::Recovery(Recovery::Retry { modality, .. }) => modality,
            Choice::Recovery(Recovery::GlobalFailure { .. }) => "",
            Choice::Forced { modality, .. } => modality,
        }
    }
}

/// One message of [`DECISION_TOPIC`].
#[derive(Debug, Clone, Serialize, JsonSchema)]
#[schemars(title = "robel.Decision")]
pub struct DecisionMessage<'a> {
    /// Seconds since the navigation started.
    pub t_s: f64,
    /// The control state the choice was made in.
    pub state: &'a str,
    /// The modality chosen; empty for a global failure.
    pub modality: &'a str,
    pub choice: &'a Choice,
}

/// The schema of [`DecisionMessage`], derived once.
fn decision_schema() -> &'static Value {
    static SCHEMA: OnceLock<Value> = OnceLock::new();
    SCHEMA.get_or_init(crate::record::schema::<DecisionMessage>)
}

/// The decisions' channel, to declare before the first decision ([`crate::record::Recorder::declare`]).
pub fn decision_channel() -> SceneMessage {
    SceneMessage::json(DECISION_TOPIC, DECISION_SCHEMA, decision_schema(), &Value::Null)
}

/// The message of `choice` made `t_s` into the navigation.
pub fn decision_message(t_s: f64, choice: &Choice) -> Result<SceneMessage> {
    let message = DecisionMessage { t_s, state: choice.state(), modality: choice.modality(), choice };
    let value = serde_json::to_value(&message).map_err(|e| Error::invalid(e.to_string()))?;
    Ok(SceneMessage::json(DECISION_TOPIC, DECISION_SCHEMA, decision_schema(), &value))
}

/// Writes `choice`, made `t_s` into the navigation, to `recorders` at `now_ns`.
pub fn send_decision(recorders: &[SharedRecorder], t_s: f64, choice: &Choice, now_ns: u64) -> Result<()> {
    if recorders.is_empty() {
        return Ok(());
    }
    let message = decision_message(t_s, choice)?;
    for r in recorders {
        r.write_message(&message, now_ns)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{ModalityValue, Reason};

    fn policy_decision() -> Choice {
        Choice::Decision(Decision {
            state: "corridor|low".into(),
            modality: "M1".into(),
            reason: Reason::Policy {
                value: 12.5,
                values: vec![
                    ModalityValue { modality: "M1".into(), q: 12.5, samples: 4 },
                    ModalityValue { modality: "M2".into(), q: f64::INFINITY, samples: 0 },
                ],
                explored: 7,
                sweeps: 3,
                converged: true,
            },
            goals: vec!["door|low".into()],
        })
    }

    #[test]
    fn a_decision_names_its_state_modality_and_reason_at_the_top() {
        let m = decision_message(2.5, &policy_decision()).unwrap();
        assert_eq!(
            (m.topic, m.schema.name.as_str(), m.message_encoding.as_str()),
            (DECISION_TOPIC, DECISION_SCHEMA, "json")
        );
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        assert_eq!(
            (v["t_s"].as_f64(), v["state"].as_str(), v["modality"].as_str()),
            (Some(2.5), Some("corridor|low"), Some("M1"))
        );
        assert_eq!(
            (v["choice"]["made_by"].as_str(), v["choice"]["reason"]["kind"].as_str()),
            (Some("decision"), Some("policy"))
        );
        assert_eq!(
            v["choice"]["reason"]["values"][1]["q"],
            Value::Null,
            "an unbounded Q is null: JSON has no infinity"
        );
        assert_eq!(v["choice"]["goals"][0], "door|low");
    }

    #[test]
    fn a_recovery_names_the_parent_state_and_a_global_failure_no_modality() {
        let retry = Choice::Recovery(Recovery::Retry {
            parent: "p".into(),
            modality: "M3".into(),
            candidates: vec!["M3".into()],
        });
        let v: Value = serde_json::from_slice(&decision_message(1.0, &retry).unwrap().data).unwrap();
        assert_eq!(
            (
                v["state"].as_str(),
                v["modality"].as_str(),
                v["choice"]["made_by"].as_str(),
                v["choice"]["kind"].as_str()
            ),
            (Some("p"), Some("M3"), Some("recovery"), Some("retry"))
        );
        let failed = Choice::Recovery(Recovery::GlobalFailure { parent: "p".into(), attempted: vec!["M1".into()] });
        let v: Value = serde_json::from_slice(&decision_message(1.0, &failed).unwrap().data).unwrap();
        assert_eq!((v["modality"].as_str(), v["choice"]["kind"].as_str()), (Some(""), Some("global_failure")));
    }

    #[test]
    fn a_forced_modality_is_published_over_the_choice_it_overrode() {
        let forced = Choice::Forced { modality: "M2".into(), overridden: Box::new(policy_decision()) };
        let v: Value = serde_json::from_slice(&decision_message(3.0, &forced).unwrap().data).unwrap();
        assert_eq!((v["state"].as_str(), v["modality"].as_str()), (Some("corridor|low"), Some("M2")));
        assert_eq!(
            (v["choice"]["made_by"].as_str(), v["choice"]["overridden"]["modality"].as_str()),
            (Some("forced"), Some("M1"))
        );
    }

    #[test]
    fn the_schema_describes_the_top_level_and_allows_null_values() {
        let s = decision_schema();
        assert_eq!(s["title"], DECISION_SCHEMA);
        for field in ["t_s", "state", "modality", "choice"] {
            assert!(s["properties"].get(field).is_some(), "{field} in {s}");
        }
        let text = s.to_string();
        for tag in [
            "\"decision\"",
            "\"recovery\"",
            "\"forced\"",
            "\"policy\"",
            "\"held\"",
            "\"back_off\"",
            "\"global_failure\"",
        ] {
            assert!(text.contains(tag), "{tag} is a documented variant: {text}");
        }
        assert!(text.contains("\"null\""), "Q may be null: {text}");
    }
}
