//! Random switching, the baseline a learned controller must beat: a
//! uniformly random modality at every change of the control state (the
//! situation, held for the same `dwell_steps` as the learning controller),
//! and a random modality after a failure. It sees what the controller sees
//! and uses nothing it learned.

use crate::control::{ControlConfig, ControlState, ControlVariables};
use crate::rng::Rng;
use crate::supervisor::{FailureReason, ModalityPolicy, Observation};

/// Chooses a random modality at each control-state change.
pub struct RandomSwitching {
    modalities: Vec<String>,
    config: ControlConfig,
    rng: Rng,
    /// Steps a new situation must hold before it counts as a change.
    pub dwell_steps: u32,
    situation: Option<String>,
    pending: Option<(String, u32)>,
    running: Option<String>,
    /// Modalities drawn in the current navigation (every change and recovery).
    pub choices: u32,
}

impl RandomSwitching {
    pub fn new(modalities: Vec<String>, config: ControlConfig, seed: u64) -> Self {
        Self {
            modalities,
            config,
            rng: Rng::new(seed, 0x2A4D),
            dwell_steps: 3,
            situation: None,
            pending: None,
            running: None,
            choices: 0,
        }
    }

    fn draw(&mut self) -> String {
        self.choices += 1;
        let m = self.modalities[self.rng.below(self.modalities.len())].clone();
        self.running = Some(m.clone());
        m
    }

    /// The control state without its modality, if observable.
    fn observe(&self, obs: &Observation<'_>) -> Option<String> {
        let v = ControlVariables::observe(obs.scan?, obs.pose?, obs.map, None, &self.config).ok()?;
        Some(ControlState::from_variables(&v, &self.config).key())
    }
}

impl ModalityPolicy for RandomSwitching {
    fn begin(&mut self, _obs: &Observation<'_>) {
        self.situation = None;
        self.pending = None;
        self.running = None;
        self.choices = 0;
    }

    fn choose(&mut self, obs: &Observation<'_>) -> String {
        let Some(running) = self.running.clone() else { return self.draw() };
        let Some(now) = self.observe(obs) else { return running };
        if self.situation.is_none() {
            self.situation = Some(now); // the first observable state: the first draw holds
            return running;
        }
        if self.situation.as_deref() == Some(now.as_str()) {
            self.pending = None;
            return running;
        }
        let held = match &mut self.pending {
            Some((k, n)) if *k == now => {
                *n += 1;
                *n
            }
            _ => {
                self.pending = Some((now.clone(), 1));
                1
            }
        };
        if held < self.dwell_steps {
            return running;
        }
        self.pending = None;
        self.situation = Some(now);
        self.draw()
    }

    fn recover(&mut self, _obs: &Observation<'_>, _reason: &FailureReason) -> Option<String> {
        Some(self.draw())
    }

    fn last_reason(&self) -> String {
        "random".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{Goal, LaserScan, PoseEstimate};
    use crate::map::Map;

    #[test]
    fn a_new_modality_is_drawn_only_when_the_situation_changes_and_holds() {
        let (goal, map) = (Goal::default(), Map::default());
        let pose = PoseEstimate { confidence: 0.9, ..Default::default() };
        let scan_at = |r: f32| {
            let mut s = LaserScan::default();
            s.ranges_m.iter_mut().for_each(|x| *x = r);
            s
        };
        let (open, cluttered) = (scan_at(8.0), scan_at(0.4));
        let obs = |scan| Observation {
            now_ns: 0,
            goal: &goal,
            pose: Some(&pose),
            scan: Some(scan),
            map: &map,
            modality: None,
            step_distance_m: 0.0,
            goal_distance_m: None,
        };
        let mut p = RandomSwitching::new(vec!["M1".into(), "M2".into()], ControlConfig::default(), 1);
        p.begin(&obs(&open));
        p.choose(&obs(&open)); // the first choice
        p.choose(&obs(&open)); // the situation is now known
        assert_eq!(p.choices, 1);
        for _ in 0..10 {
            p.choose(&obs(&open));
        }
        assert_eq!(p.choices, 1, "no change, no draw");
        p.choose(&obs(&cluttered));
        p.choose(&obs(&cluttered));
        p.choose(&obs(&open));
        assert_eq!(p.choices, 1, "a change that does not hold is no change");
        for _ in 0..3 {
            p.choose(&obs(&cluttered));
        }
        assert_eq!(p.choices, 2, "held for dwell_steps: one draw");
        let drawn: std::collections::BTreeSet<String> =
            (0..40).map(|_| p.recover(&obs(&open), &FailureReason::NoProgress).unwrap()).collect();
        assert_eq!(drawn.len(), 2, "recovery draws among every modality");
    }
}
