//! The JSON form of recorded messages, so that Foxglove shows them field by
//! field and a replay rebuilds the exact `#[repr(C)]` values.
//!
//! The form itself is derived on the SDK's message types (serde, with
//! [`json_float`](crate::data::json_float) for the floats: non-finite ones
//! are the strings `"NaN"`, `"Infinity"`, `"-Infinity"`), so a new field is
//! recorded without a change here. A message is an object with one key per
//! field (padding fields left out), named as in the Rust struct; nested
//! structs are objects, arrays are arrays. This module adds what a
//! recording needs around it: decoding that names the offending field
//! (`ranges_m[12]: invalid type ...`), re-stamping a replayed message, and
//! the JSON Schema with nested messages inlined (one self-contained schema
//! per channel, as MCAP's `jsonschema` encoding expects).

use schemars::generate::SchemaSettings;
use schemars::JsonSchema;
use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::Value;

use crate::data::Datum;

/// A message with a JSON form and a JSON Schema: every datum of
/// [`for_each_datum!`](robel_sm::for_each_datum).
pub trait JsonMessage: Datum + Serialize + DeserializeOwned + JsonSchema {}

impl<T: Datum + Serialize + DeserializeOwned + JsonSchema> JsonMessage for T {}

/// The message's JSON form.
pub fn encode<T: JsonMessage>(value: &T) -> Vec<u8> {
    serde_json::to_vec(value).expect("a message serializes (non-finite floats are strings)")
}

/// Decodes a recorded message of type `T`; with `restamp`, its `stamp_ns`
/// is replaced first. Unknown and missing fields, wrong types and numbers
/// out of range are refused, naming the field.
pub fn decode<T: JsonMessage>(data: &[u8], restamp: Option<u64>) -> std::result::Result<T, String> {
    let mut v: Value = serde_json::from_slice(data).map_err(|e| format!("not JSON: {e}"))?;
    // serde would also read a struct from an array of its fields in order.
    let Some(obj) = v.as_object_mut() else {
        return Err(format!("message: expected an object, found {}", crate::error::json_kind(&v)));
    };
    if let Some(t) = restamp {
        obj.insert("stamp_ns".into(), t.into());
    }
    serde_path_to_error::deserialize(v).map_err(|e| {
        let path = e.path().to_string();
        let at = if path == "." { "message".to_string() } else { path };
        format!("{at}: {}", e.into_inner())
    })
}

/// The JSON Schema of `T` (draft 2020-12, nested messages inlined): its
/// title (`robel.LaserScan`) names the MCAP schema. For any recorded JSON
/// message, a datum or robel's own (`robel.NavEvent`).
pub fn schema<T: JsonSchema>() -> Value {
    let generator = SchemaSettings::draft2020_12().with(|s| s.inline_subschemas = true).into_generator();
    generator.into_root_schema_for::<T>().to_value()
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;
    use crate::data::*;

    fn round_trip<T: JsonMessage + PartialEq>(v: &T) {
        let text = encode(v);
        let back: T = decode(&text, None).unwrap();
        assert_eq!(&back, v, "{}", String::from_utf8_lossy(&text));
    }

    fn to_value<T: JsonMessage>(v: &T) -> Value {
        serde_json::from_slice(&encode(v)).unwrap()
    }

    fn decode_value<T: JsonMessage>(v: &Value) -> Result<T, String> {
        decode(&serde_json::to_vec(v).unwrap(), None)
    }

    #[test]
    fn values_come_back_bit_for_bit() {
        let mut scan = LaserScan { stamp_ns: 123_456_789_012, valid_beams: 3, ..Default::default() };
        for (i, r) in scan.ranges_m.iter_mut().enumerate() {
            *r = 0.1 + i as f32 * 0.0137;
        }
        round_trip(&scan);
        assert_eq!(to_value(&scan)["ranges_m"][0], json!(0.1), "the shortest f32 decimal");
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
        round_trip(&GroundTruth {
            stamp_ns: 3,
            pose: Pose::new(1.0, 2.0, 0.5),
            v_mps: 0.3,
            omega_radps: f64::INFINITY,
        });
    }

    #[test]
    fn fields_are_in_struct_order_without_padding() {
        let text =
            String::from_utf8(encode(&Goal { stamp_ns: 1, goal_id: 7, _pad: 9, x_m: 1.0, y_m: 2.5, tolerance_m: 0.3 }))
                .unwrap();
        assert_eq!(text, r#"{"stamp_ns":1,"goal_id":7,"x_m":1.0,"y_m":2.5,"tolerance_m":0.3}"#);
    }

    #[test]
    fn non_finite_floats_are_strings() {
        let mut scan = LaserScan::default();
        scan.ranges_m[0] = f32::NAN;
        scan.ranges_m[1] = f32::NEG_INFINITY;
        let j = to_value(&scan);
        assert_eq!(
            (j["ranges_m"][0].clone(), j["ranges_m"][1].clone(), j["ranges_m"][2].clone()),
            (json!("NaN"), json!("-Infinity"), json!("Infinity"))
        );
        let back: LaserScan = decode_value(&j).unwrap();
        assert!(
            back.ranges_m[0].is_nan() && back.ranges_m[1] == f32::NEG_INFINITY && back.ranges_m[2] == f32::INFINITY
        );
    }

    #[test]
    fn bad_json_names_the_field() {
        let mut j = to_value(&LaserScan::default());
        j["ranges_m"][12] = json!(true);
        let e = decode_value::<LaserScan>(&j).unwrap_err();
        assert!(e.starts_with("ranges_m[12]: invalid type: boolean `true`, expected a number"), "{e}");
        let mut j = to_value(&Goal::default());
        j["goal_id"] = json!(-1);
        assert!(decode_value::<Goal>(&j).unwrap_err().starts_with("goal_id: invalid value: integer `-1`"));
        j["goal_id"] = json!(5_000_000_000u64);
        assert!(decode_value::<Goal>(&j).unwrap_err().contains("expected u32"));
        let mut j = to_value(&OdoPose::default());
        j["estimate"].as_object_mut().unwrap().remove("pose");
        let e = decode_value::<OdoPose>(&j).unwrap_err();
        assert_eq!(e, "estimate: missing field `pose`");
        let mut j = to_value(&SpeedRef::default());
        j["speed"] = json!(1);
        assert!(decode_value::<SpeedRef>(&j).unwrap_err().starts_with("speed: unknown field `speed`"));
        let mut j = to_value(&LaserScan::default());
        j["ranges_m"].as_array_mut().unwrap().pop();
        let e = decode_value::<LaserScan>(&j).unwrap_err();
        assert!(e.starts_with("ranges_m: invalid length 360, expected an array of 361 elements"), "{e}");
        let e = decode::<Goal>(b"[1, 2]", None).unwrap_err();
        assert_eq!(e, "message: expected an object, found an array");
    }

    #[test]
    fn restamping_replaces_the_stamp() {
        let g: Goal = decode(&encode(&Goal { stamp_ns: 1, ..Default::default() }), Some(77)).unwrap();
        assert_eq!(g.stamp_ns, 77);
    }

    #[test]
    fn schemas_describe_every_field() {
        let s = schema::<LaserScan>();
        assert_eq!(s["title"], "robel.LaserScan");
        assert_eq!(s["properties"]["ranges_m"]["maxItems"], 361);
        assert_eq!(s["properties"]["ranges_m"]["items"]["type"], "number");
        assert_eq!(s["properties"]["valid_beams"]["type"], "integer");
        assert_eq!(s["additionalProperties"], json!(false));
        let s = schema::<OdoPose>();
        assert_eq!(s["properties"]["estimate"]["properties"]["pose"]["properties"]["theta_rad"]["type"], "number");
        assert_eq!(s["properties"]["estimate"]["properties"]["covariance"]["maxItems"], 9);
        assert!(s.get("$defs").is_none(), "nested messages are inlined: {s}");
        let s = schema::<Goal>();
        assert!(s["properties"].get("_pad").is_none());
        assert_eq!(s["properties"].as_object().unwrap().len(), 5);
        let s = schema::<Waypoints>();
        assert_eq!(s["properties"]["xy_m"]["items"]["maxItems"], 2);
    }
}
