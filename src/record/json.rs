//! The JSON encoding of every datum, and its JSON Schema, so that Foxglove
//! shows recorded messages field by field and a replay rebuilds the exact
//! `#[repr(C)]` values.
//!
//! A message is an object with one key per field (padding fields left out),
//! named as in the Rust struct; nested structs are objects, arrays are
//! arrays. Integers are JSON integers. An `f32` is written with the fewest
//! digits that still read back to the same `f32` (`0.1`, not
//! `0.10000000149011612`); an `f64` with the fewest digits that read back
//! to the same `f64`. JSON has no NaN or infinity: those are written as the
//! strings `"NaN"`, `"Infinity"`, `"-Infinity"` (the schema says `number`;
//! robel's own scans never hold them, since `sick` replaces them).
//! Decoding refuses unknown and missing fields, wrong types and integers
//! out of range, naming the field (`ranges_m[12]: expected a number`).

use serde_json::{json, Map, Value};

use crate::data::*;
use crate::error::json_kind;

/// A value with a JSON form and a JSON Schema.
pub trait JsonField: Sized {
    fn to_json(&self) -> Value;
    /// Reads the value back; `path` names the field in errors.
    fn from_json(v: &Value, path: &str) -> Result<Self, String>;
    fn schema() -> Value;
}

fn name(path: &str) -> &str {
    if path.is_empty() {
        "message"
    } else {
        path
    }
}

fn join(path: &str, field: &str) -> String {
    if path.is_empty() {
        field.to_string()
    } else {
        format!("{path}.{field}")
    }
}

fn float_to_json(x: f64) -> Value {
    if x.is_nan() {
        json!("NaN")
    } else if x == f64::INFINITY {
        json!("Infinity")
    } else if x == f64::NEG_INFINITY {
        json!("-Infinity")
    } else {
        json!(x)
    }
}

fn float_from_json(v: &Value, path: &str) -> Result<f64, String> {
    match v {
        Value::Number(n) => n.as_f64().ok_or_else(|| format!("{}: {n} is not a float", name(path))),
        Value::String(s) if s == "NaN" => Ok(f64::NAN),
        Value::String(s) if s == "Infinity" => Ok(f64::INFINITY),
        Value::String(s) if s == "-Infinity" => Ok(f64::NEG_INFINITY),
        other => Err(format!(
            "{}: expected a number (or \"NaN\", \"Infinity\", \"-Infinity\"), found {}",
            name(path),
            json_kind(other)
        )),
    }
}

impl JsonField for f64 {
    fn to_json(&self) -> Value {
        float_to_json(*self)
    }
    fn from_json(v: &Value, path: &str) -> Result<Self, String> {
        float_from_json(v, path)
    }
    fn schema() -> Value {
        json!({"type": "number"})
    }
}

impl JsonField for f32 {
    fn to_json(&self) -> Value {
        if !self.is_finite() {
            return float_to_json(*self as f64);
        }
        // The shortest decimal of the f32, if it reads back through f64 to the same f32.
        let short: f64 = self.to_string().parse().unwrap_or(*self as f64);
        float_to_json(if short as f32 == *self { short } else { *self as f64 })
    }
    fn from_json(v: &Value, path: &str) -> Result<Self, String> {
        let x = float_from_json(v, path)?;
        if x.is_finite() && x.abs() > f32::MAX as f64 {
            return Err(format!("{}: {x} is out of range for a 32-bit float", name(path)));
        }
        Ok(x as f32)
    }
    fn schema() -> Value {
        json!({"type": "number"})
    }
}

macro_rules! json_int {
    ($t:ty) => {
        impl JsonField for $t {
            fn to_json(&self) -> Value {
                json!(*self)
            }
            fn from_json(v: &Value, path: &str) -> Result<Self, String> {
                let n = v.as_u64().ok_or_else(|| {
                    format!("{}: expected a non-negative integer, found {}", name(path), if v.is_number() { v.to_string() } else { json_kind(v).to_string() })
                })?;
                <$t>::try_from(n).map_err(|_| format!("{}: {n} is out of range for {}", name(path), stringify!($t)))
            }
            fn schema() -> Value {
                json!({"type": "integer", "minimum": 0, "maximum": <$t>::MAX})
            }
        }
    };
}
json_int!(u32);
json_int!(u64);

impl<T: JsonField + Copy + Default, const N: usize> JsonField for [T; N] {
    fn to_json(&self) -> Value {
        Value::Array(self.iter().map(JsonField::to_json).collect())
    }
    fn from_json(v: &Value, path: &str) -> Result<Self, String> {
        let a =
            v.as_array().ok_or_else(|| format!("{}: expected an array of {N}, found {}", name(path), json_kind(v)))?;
        if a.len() != N {
            return Err(format!("{}: expected {N} elements, found {}", name(path), a.len()));
        }
        let mut out = [T::default(); N];
        for (i, (o, e)) in out.iter_mut().zip(a).enumerate() {
            *o = T::from_json(e, &format!("{}[{i}]", name(path)))?;
        }
        Ok(out)
    }
    fn schema() -> Value {
        json!({"type": "array", "items": T::schema(), "minItems": N, "maxItems": N})
    }
}

fn schema_of<S, F: JsonField>(_field: fn(&S) -> &F) -> Value {
    F::schema()
}

macro_rules! json_struct {
    ($ty:ident, $doc:literal { $($field:ident),* $(,)? }) => {
        impl JsonField for $ty {
            fn to_json(&self) -> Value {
                let mut m = Map::new();
                $( m.insert(stringify!($field).into(), self.$field.to_json()); )*
                Value::Object(m)
            }
            fn from_json(v: &Value, path: &str) -> Result<Self, String> {
                let obj = v.as_object().ok_or_else(|| format!("{}: expected an object, found {}", name(path), json_kind(v)))?;
                const FIELDS: &[&str] = &[$(stringify!($field)),*];
                if let Some(k) = obj.keys().find(|k| !FIELDS.contains(&k.as_str())) {
                    return Err(format!("{}: unknown field '{k}' (fields of {}: {})", name(path), stringify!($ty), FIELDS.join(", ")));
                }
                let mut out = $ty::default();
                $(
                    let p = join(path, stringify!($field));
                    let value = obj.get(stringify!($field)).ok_or_else(|| format!("{}: missing field '{p}'", name(path)))?;
                    out.$field = JsonField::from_json(value, &p)?;
                )*
                Ok(out)
            }
            fn schema() -> Value {
                let mut props = Map::new();
                $( props.insert(stringify!($field).into(), schema_of(|s: &$ty| &s.$field)); )*
                json!({
                    "title": concat!("robel.", stringify!($ty)),
                    "description": $doc,
                    "type": "object",
                    "properties": props,
                    "required": [$(stringify!($field)),*],
                    "additionalProperties": false,
                })
            }
        }
    };
}

json_struct!(Pose, "Planar pose, map frame: metres, radians." { x_m, y_m, theta_rad });
json_struct!(LaserScan, "Laser scan, robot frame: beam i at angle_min_rad + i * angle_increment_rad; a range above range_max_m is no return." {
    stamp_ns, angle_min_rad, angle_increment_rad, range_max_m, valid_beams, ranges_m
});
json_struct!(WheelEncoders, "Cumulative wheel travel, metres." { stamp_ns, left_m, right_m });
json_struct!(PoseEstimate, "Pose estimate with row-major 3x3 covariance over (x, y, theta) and confidence in [0, 1]." {
    stamp_ns, pose, covariance, confidence
});
json_struct!(OdoPose, "Dead-reckoning pose and the distance integrated so far." { stamp_ns, estimate, travelled_m });
json_struct!(SpeedRef, "Speed reference, robot frame." { stamp_ns, v_mps, omega_radps });
json_struct!(Waypoints, "Planned path, map frame; the first len points of xy_m are meaningful; status 0 ok, 1 no path." {
    stamp_ns, plan_id, status, len, goal_id, xy_m
});
json_struct!(Goal, "Navigation goal, map frame." { stamp_ns, goal_id, x_m, y_m, tolerance_m });
json_struct!(Bumper, "Bumper: contact 1 while touching; contacts counted since start; where the last one happened." {
    stamp_ns, contact, contacts, x_m, y_m
});
json_struct!(Motion, "Motion command sent to the base; stale 1 when the effector stopped on a stale reference." {
    stamp_ns, v_mps, omega_radps, stale
});
json_struct!(GroundTruth, "The simulator's true pose and speeds (scoring only)." { stamp_ns, pose, v_mps, omega_radps });

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip<T: JsonField + PartialEq + std::fmt::Debug>(v: &T) {
        let text = serde_json::to_string(&v.to_json()).unwrap();
        let back = T::from_json(&serde_json::from_str(&text).unwrap(), "").unwrap();
        assert_eq!(&back, v, "{text}");
    }

    #[test]
    fn values_come_back_bit_for_bit() {
        let mut scan = LaserScan { stamp_ns: 123_456_789_012, valid_beams: 3, ..Default::default() };
        for (i, r) in scan.ranges_m.iter_mut().enumerate() {
            *r = 0.1 + i as f32 * 0.0137;
        }
        round_trip(&scan);
        let j = scan.to_json();
        assert_eq!(j["ranges_m"][0], json!(0.1), "the shortest f32 decimal");
        round_trip(&PoseEstimate {
            stamp_ns: 5,
            pose: Pose::new(1.0 / 3.0, -2.5, 3.1),
            covariance: [
                0.1,
                1e-300,
                -1.507_120_874_392_643_2e-19,
                2.747_308_827_182_308_3e-22,
                2.0,
                0.0,
                0.0,
                0.0,
                5e-7,
            ],
            confidence: 0.75,
        });
        round_trip(&Waypoints::from_points(9, 2, &[[1.0, 2.0], [3.5, -4.25]]));
        round_trip(&Goal { stamp_ns: 1, goal_id: 7, _pad: 0, x_m: 1.0, y_m: 2.0, tolerance_m: 0.3 });
        round_trip(&Motion { stamp_ns: 1, v_mps: 0.2, omega_radps: -0.1, stale: 1, _pad: 0 });
    }

    #[test]
    fn non_finite_floats_are_strings() {
        let mut scan = LaserScan::default();
        scan.ranges_m[0] = f32::NAN;
        scan.ranges_m[1] = f32::NEG_INFINITY;
        let j = scan.to_json();
        assert_eq!(
            (j["ranges_m"][0].clone(), j["ranges_m"][1].clone(), j["ranges_m"][2].clone()),
            (json!("NaN"), json!("-Infinity"), json!("Infinity"))
        );
        let back = LaserScan::from_json(&j, "").unwrap();
        assert!(
            back.ranges_m[0].is_nan() && back.ranges_m[1] == f32::NEG_INFINITY && back.ranges_m[2] == f32::INFINITY
        );
    }

    #[test]
    fn bad_json_names_the_field() {
        let mut j = LaserScan::default().to_json();
        j["ranges_m"][12] = json!(true);
        assert!(LaserScan::from_json(&j, "").unwrap_err().contains("ranges_m[12]: expected a number"));
        let mut j = Goal::default().to_json();
        j["goal_id"] = json!(-1);
        assert!(Goal::from_json(&j, "").unwrap_err().contains("goal_id"));
        j["goal_id"] = json!(5_000_000_000u64);
        assert!(Goal::from_json(&j, "").unwrap_err().contains("out of range for u32"));
        let mut j = OdoPose::default().to_json();
        j["estimate"].as_object_mut().unwrap().remove("pose");
        assert!(OdoPose::from_json(&j, "").unwrap_err().contains("missing field 'estimate.pose'"));
        let mut j = SpeedRef::default().to_json();
        j["speed"] = json!(1);
        assert!(SpeedRef::from_json(&j, "").unwrap_err().contains("unknown field 'speed'"));
        let mut j = LaserScan::default().to_json();
        j["ranges_m"].as_array_mut().unwrap().pop();
        assert!(LaserScan::from_json(&j, "").unwrap_err().contains("expected 361 elements, found 360"));
    }

    #[test]
    fn schemas_describe_every_field() {
        let s = LaserScan::schema();
        assert_eq!(s["title"], "robel.LaserScan");
        assert_eq!(s["properties"]["ranges_m"]["maxItems"], 361);
        assert_eq!(s["properties"]["valid_beams"]["type"], "integer");
        let s = OdoPose::schema();
        assert_eq!(s["properties"]["estimate"]["properties"]["pose"]["properties"]["theta_rad"]["type"], "number");
        assert!(Goal::schema()["properties"].get("_pad").is_none());
    }
}
