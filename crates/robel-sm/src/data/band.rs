//! The elastic band a motion generator follows, for display and logs.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{json_float, ZeroCopySend};

/// Bubbles an [`ElasticBand`] holds at most.
pub const BAND_CAPACITY: usize = 128;

/// The elastic band of the `elastic_band` function after its step, map
/// frame: the first `len` entries of `bubbles` are the bubbles' centres and
/// radii (x, y, ρ in metres) from the robot to the band's far end. `state`
/// is the function's: 0 no input, 1 no plan, 2 following, 3 blocked, 4
/// arrived. `plan_id` is the plan the band was made from. Datum `band`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema)]
#[repr(C)]
#[type_name("robel::ElasticBand")]
#[serde(deny_unknown_fields)]
#[schemars(title = "robel.ElasticBand")]
pub struct ElasticBand {
    pub stamp_ns: u64,
    pub plan_id: u32,
    pub len: u32,
    pub state: u32,
    #[serde(skip)]
    pub _pad: u32,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    #[schemars(schema_with = "json_float::schema::<[[f64; 3]; BAND_CAPACITY]>")]
    pub bubbles: [[f64; 3]; BAND_CAPACITY],
}

impl Default for ElasticBand {
    fn default() -> Self {
        Self { stamp_ns: 0, plan_id: 0, len: 0, state: 0, _pad: 0, bubbles: [[0.0; 3]; BAND_CAPACITY] }
    }
}

impl ElasticBand {
    pub const STATE_NO_INPUT: u32 = 0;
    pub const STATE_NO_PLAN: u32 = 1;
    pub const STATE_FOLLOWING: u32 = 2;
    pub const STATE_BLOCKED: u32 = 3;
    pub const STATE_ARRIVED: u32 = 4;

    /// The bubbles in use.
    pub fn as_slice(&self) -> &[[f64; 3]] {
        &self.bubbles[..(self.len as usize).min(BAND_CAPACITY)]
    }

    /// A band of `bubbles`; more than [`BAND_CAPACITY`] are thinned evenly,
    /// keeping both ends.
    pub fn from_bubbles(stamp_ns: u64, plan_id: u32, state: u32, bubbles: &[[f64; 3]]) -> Self {
        let mut b = Self { stamp_ns, plan_id, state, ..Self::default() };
        b.len = super::thin_into(bubbles, &mut b.bubbles) as u32;
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_bands_keep_both_ends() {
        let many: Vec<[f64; 3]> = (0..300).map(|i| [i as f64, 0.0, 0.5]).collect();
        let b = ElasticBand::from_bubbles(1, 2, ElasticBand::STATE_FOLLOWING, &many);
        assert_eq!(b.as_slice().len(), BAND_CAPACITY);
        assert_eq!((b.as_slice()[0][0], b.as_slice()[BAND_CAPACITY - 1][0]), (0.0, 299.0));
        let few = ElasticBand::from_bubbles(1, 2, ElasticBand::STATE_BLOCKED, &many[..3]);
        assert_eq!((few.len, few.state), (3, 3));
    }
}
