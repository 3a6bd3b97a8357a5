//! The JSON form of the messages' floating-point fields, for
//! `#[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]`.
//!
//! JSON has no NaN or infinity, and serde_json writes them as `null`, which
//! then cannot be read back as a float: a recording of a device that sent a
//! NaN could not be replayed. Here a non-finite value is written as the
//! string `"NaN"`, `"Infinity"` or `"-Infinity"` and read back from it; a
//! finite value is a JSON number (an `f32` with the fewest digits that read
//! back to the same `f32`: `0.1`, not `0.10000000149011612`). Reading an
//! `f32` refuses a finite number beyond its range instead of making it an
//! infinity. Fixed arrays of any length are handled element by element,
//! with their length checked. Serializers that are not human-readable get
//! the plain floats.

use std::fmt;
use std::marker::PhantomData;

use schemars::{json_schema, Schema, SchemaGenerator};
use serde::de::{self, Deserializer, IgnoredAny, SeqAccess, Visitor};
use serde::ser::{SerializeSeq, Serializer};
use serde::{Deserialize, Serialize};

/// A float, or a fixed array of floats (nested arrays included).
pub trait JsonFloats: Sized {
    fn write<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error>;
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error>;
    fn schema(generator: &mut SchemaGenerator) -> Schema;
}

/// Serializes a float field (see the module doc).
pub fn ser<T: JsonFloats, S: Serializer>(value: &T, s: S) -> Result<S::Ok, S::Error> {
    value.write(s)
}

/// Deserializes a float field (see the module doc).
pub fn de<'de, T: JsonFloats, D: Deserializer<'de>>(d: D) -> Result<T, D::Error> {
    T::read(d)
}

/// The JSON Schema of a float field, for `#[schemars(schema_with = ...)]` on
/// arrays longer than schemars' own (32 elements).
pub fn schema<T: JsonFloats>(generator: &mut SchemaGenerator) -> Schema {
    T::schema(generator)
}

fn non_finite_name(x: f64) -> Option<&'static str> {
    if x.is_nan() {
        Some("NaN")
    } else if x == f64::INFINITY {
        Some("Infinity")
    } else if x == f64::NEG_INFINITY {
        Some("-Infinity")
    } else {
        None
    }
}

struct FloatVisitor;

impl Visitor<'_> for FloatVisitor {
    type Value = f64;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a number (or \"NaN\", \"Infinity\", \"-Infinity\")")
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<f64, E> {
        Ok(v)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<f64, E> {
        Ok(v as f64)
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<f64, E> {
        Ok(v as f64)
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<f64, E> {
        match v {
            "NaN" => Ok(f64::NAN),
            "Infinity" => Ok(f64::INFINITY),
            "-Infinity" => Ok(f64::NEG_INFINITY),
            _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
        }
    }
}

fn read_float<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    if d.is_human_readable() {
        d.deserialize_any(FloatVisitor)
    } else {
        d.deserialize_f64(FloatVisitor)
    }
}

impl JsonFloats for f64 {
    fn write<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match non_finite_name(*self) {
            Some(name) if s.is_human_readable() => s.serialize_str(name),
            _ => s.serialize_f64(*self),
        }
    }
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        read_float(d)
    }
    fn schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({"type": "number"})
    }
}

impl JsonFloats for f32 {
    fn write<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match non_finite_name(*self as f64) {
            Some(name) if s.is_human_readable() => s.serialize_str(name),
            _ => s.serialize_f32(*self),
        }
    }
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let x = read_float(d)?;
        if x.is_finite() && x.abs() > f32::MAX as f64 {
            return Err(de::Error::custom(format!("{x} is out of range for a 32-bit float")));
        }
        Ok(x as f32)
    }
    fn schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({"type": "number"})
    }
}

/// One array element, written and read through [`JsonFloats`].
struct Element<T>(T);

impl<T: JsonFloats> Serialize for Element<&T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.0.write(s)
    }
}

impl<'de, T: JsonFloats> Deserialize<'de> for Element<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        T::read(d).map(Element)
    }
}

struct ArrayVisitor<T, const N: usize>(PhantomData<T>);

impl<'de, T: JsonFloats + Copy + Default, const N: usize> Visitor<'de> for ArrayVisitor<T, N> {
    type Value = [T; N];
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "an array of {N} elements")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[T; N], A::Error> {
        let mut out = [T::default(); N];
        for (i, slot) in out.iter_mut().enumerate() {
            match seq.next_element::<Element<T>>()? {
                Some(Element(v)) => *slot = v,
                None => return Err(de::Error::invalid_length(i, &self)),
            }
        }
        let mut found = N;
        while seq.next_element::<IgnoredAny>()?.is_some() {
            found += 1;
        }
        if found > N {
            return Err(de::Error::invalid_length(found, &self));
        }
        Ok(out)
    }
}

impl<T: JsonFloats + Copy + Default, const N: usize> JsonFloats for [T; N] {
    fn write<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(N))?;
        for v in self {
            seq.serialize_element(&Element(v))?;
        }
        seq.end()
    }
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_seq(ArrayVisitor::<T, N>(PhantomData))
    }
    fn schema(generator: &mut SchemaGenerator) -> Schema {
        json_schema!({"type": "array", "items": T::schema(generator), "minItems": N, "maxItems": N})
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize, Deserialize, Debug, PartialEq)]
    struct Probe {
        #[serde(serialize_with = "ser", deserialize_with = "de")]
        a: f32,
        #[serde(serialize_with = "ser", deserialize_with = "de")]
        b: [[f64; 2]; 3],
    }

    fn json(p: &Probe) -> String {
        serde_json::to_string(p).unwrap()
    }

    #[test]
    fn finite_values_are_shortest_numbers_and_come_back_bit_for_bit() {
        let p = Probe { a: 0.1, b: [[1.0 / 3.0, -2.5], [1e-300, 0.0], [5e-7, 2.0]] };
        let text = json(&p);
        assert!(text.starts_with(r#"{"a":0.1,"#), "{text}");
        assert_eq!(serde_json::from_str::<Probe>(&text).unwrap(), p);
    }

    #[test]
    fn non_finite_values_are_strings() {
        let p = Probe { a: f32::NEG_INFINITY, b: [[f64::NAN, f64::INFINITY], [0.0; 2], [0.0; 2]] };
        let text = json(&p);
        assert!(text.contains(r#""a":"-Infinity""#) && text.contains(r#"["NaN","Infinity"]"#), "{text}");
        let back: Probe = serde_json::from_str(&text).unwrap();
        assert!(back.a == f32::NEG_INFINITY && back.b[0][0].is_nan() && back.b[0][1] == f64::INFINITY);
    }

    #[test]
    fn bad_values_and_lengths_are_refused() {
        let err = |t: &str| serde_json::from_str::<Probe>(t).unwrap_err().to_string();
        assert!(err(r#"{"a":1e40,"b":[[0,0],[0,0],[0,0]]}"#).contains("out of range for a 32-bit float"));
        assert!(err(r#"{"a":"nan","b":[[0,0],[0,0],[0,0]]}"#).contains("expected a number"));
        assert!(err(r#"{"a":true,"b":[[0,0],[0,0],[0,0]]}"#).contains("expected a number"));
        assert!(err(r#"{"a":0,"b":[[0,0],[0,0]]}"#).contains("invalid length 2, expected an array of 3 elements"));
        assert!(err(r#"{"a":0,"b":[[0,0],[0,0],[0,0],[0,0]]}"#).contains("invalid length 4"));
    }

    #[test]
    fn arrays_have_their_length_in_the_schema() {
        let mut generator = SchemaGenerator::default();
        let s = schema::<[f32; 361]>(&mut generator);
        assert_eq!(s.get("maxItems"), Some(&serde_json::json!(361)));
        assert_eq!(s.get("items"), Some(&serde_json::json!({"type": "number"})));
    }
}
