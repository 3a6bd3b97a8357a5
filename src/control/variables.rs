//! The control variables (paper section 3.2), computed from the actors' own
//! data: the latest laser scan, the localizer's estimate, the map and the
//! running modality. [`super::ControlState::from_variables`] discretizes them.

use super::{angular_variation, cluttering, unmapped_share, ControlConfig};
use crate::data::{LaserScan, PoseEstimate};
use crate::map::{CellColour, Map};
use crate::{Error, Result};

/// The continuous control variables of one observation.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlVariables {
    /// Weighted mean nearness of the obstacles ahead, in [0, 1] (see [`cluttering`]).
    pub clutter: f64,
    /// Discontinuities of the range profile (see [`angular_variation`]).
    pub angular_variation: f64,
    /// Position inaccuracy: worst-axis 1-σ of the localizer's covariance, metres.
    pub inaccuracy_m: f64,
    /// The localizer's confidence, in [0, 1].
    pub confidence: f64,
    /// Share of nearby returns the map does not explain (see [`unmapped_share`]);
    /// computed only when the variable is configured.
    pub unmapped: Option<f64>,
    /// Areas left on the route to the goal (see [`ControlConfig::route_areas`]);
    /// set by the caller, who knows the route.
    pub route_areas_left: Option<usize>,
    /// The index in `map.topology.cells` of the cell containing the estimated position.
    pub cell: Option<usize>,
    /// That cell's colour.
    pub colour: Option<CellColour>,
    /// The running modality.
    pub modality: Option<String>,
    /// Laser beams ignored because their range was NaN or negative.
    pub invalid_beams: usize,
}

impl ControlVariables {
    /// Computes the variables; a pose, covariance or confidence that is not a
    /// finite number is an error naming the field (NaN laser beams are skipped and counted).
    pub fn observe(
        scan: &LaserScan,
        pose: &PoseEstimate,
        map: &Map,
        modality: Option<&str>,
        config: &ControlConfig,
    ) -> Result<Self> {
        let p = &pose.pose;
        if !(p.x_m.is_finite() && p.y_m.is_finite() && p.theta_rad.is_finite()) {
            return Err(Error::invalid(format!(
                "pose estimate at {} ns: position ({}, {}, {}) is not finite",
                pose.stamp_ns, p.x_m, p.y_m, p.theta_rad
            )));
        }
        if let Some(i) = pose.covariance.iter().position(|c| !c.is_finite()) {
            return Err(Error::invalid(format!(
                "pose estimate at {} ns: covariance[{i}] is {}",
                pose.stamp_ns, pose.covariance[i]
            )));
        }
        if !(pose.confidence.is_finite() && (0.0..=1.0).contains(&pose.confidence)) {
            return Err(Error::invalid(format!(
                "pose estimate at {} ns: confidence {} is not in [0, 1]",
                pose.stamp_ns, pose.confidence
            )));
        }
        let (clutter, invalid_beams) = cluttering(scan, config);
        let cell = map.topology.cell_index_at(p.x_m, p.y_m);
        Ok(Self {
            clutter,
            angular_variation: angular_variation(scan, config),
            inaccuracy_m: pose.position_sigma_m(),
            confidence: pose.confidence,
            unmapped: config.unmapped.map(|_| unmapped_share(scan, p, map, config)),
            route_areas_left: None,
            cell,
            colour: cell.map(|c| map.topology.cells[c].colour),
            modality: modality.map(str::to_string),
            invalid_beams,
        })
    }
}
