//! A request line's top-level members as the client wrote them: parsing
//! into a `serde_json::Value` keeps the last of two equal keys and turns an
//! integer beyond 64 bits into a float, so the protocol looks at the text
//! itself to refuse a duplicated key and to echo the `id` exactly as sent.
//!
//! ```
//! use robel::daemon::members::{members, RequestId};
//! let line = r#"{"cmd": "status", "id": 123456789012345678901234567890}"#;
//! let m = members(line).unwrap();
//! assert_eq!(m[1], ("id".to_string(), "123456789012345678901234567890"));
//! assert_eq!(RequestId::new(m[1].1).json(), "123456789012345678901234567890");
//! ```
//!
//! It only scans text that `serde_json` has already accepted as one object.

use serde_json::Value;

/// A request's `id`: its JSON text exactly as the client sent it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RequestId(String);

impl RequestId {
    pub fn new(json: &str) -> RequestId {
        RequestId(json.trim().to_string())
    }

    /// The id's JSON text, as sent.
    pub fn json(&self) -> &str {
        &self.0
    }

    /// The id as a JSON value (a float for an integer beyond 64 bits).
    pub fn value(&self) -> Value {
        serde_json::from_str(&self.0).unwrap_or(Value::Null)
    }
}

/// The top-level members of a JSON object text, in order: (key, the
/// value's text). `None` if the text is not a single object.
pub fn members(text: &str) -> Option<Vec<(String, &str)>> {
    let b = text.as_bytes();
    let mut i = skip_ws(b, 0);
    if b.get(i) != Some(&b'{') {
        return None;
    }
    i = skip_ws(b, i + 1);
    let mut out = Vec::new();
    if b.get(i) == Some(&b'}') {
        return Some(out);
    }
    loop {
        let key_end = string_end(b, i)?;
        let key: String = serde_json::from_str(text.get(i..key_end)?).ok()?;
        i = skip_ws(b, key_end);
        if b.get(i) != Some(&b':') {
            return None;
        }
        let start = skip_ws(b, i + 1);
        let end = value_end(b, start)?;
        out.push((key, text.get(start..end)?));
        i = skip_ws(b, end);
        match b.get(i) {
            Some(b',') => i = skip_ws(b, i + 1),
            Some(b'}') => return Some(out),
            _ => return None,
        }
    }
}

fn skip_ws(b: &[u8], mut i: usize) -> usize {
    while b.get(i).is_some_and(|c| matches!(c, b' ' | b'\t' | b'\n' | b'\r')) {
        i += 1;
    }
    i
}

/// The index after the string starting at `i`.
fn string_end(b: &[u8], i: usize) -> Option<usize> {
    if b.get(i) != Some(&b'"') {
        return None;
    }
    let mut j = i + 1;
    loop {
        match b.get(j)? {
            b'\\' => j += 2,
            b'"' => return Some(j + 1),
            _ => j += 1,
        }
    }
}

/// The index after the value starting at `i`.
fn value_end(b: &[u8], i: usize) -> Option<usize> {
    match b.get(i)? {
        b'"' => string_end(b, i),
        b'{' | b'[' => {
            let mut depth = 0usize;
            let mut j = i;
            loop {
                match b.get(j)? {
                    b'"' => j = string_end(b, j)?,
                    b'{' | b'[' => {
                        depth += 1;
                        j += 1;
                    }
                    b'}' | b']' => {
                        depth -= 1;
                        j += 1;
                        if depth == 0 {
                            return Some(j);
                        }
                    }
                    _ => j += 1,
                }
            }
        }
        _ => {
            let mut j = i;
            while b.get(j).is_some_and(|c| !matches!(c, b',' | b'}' | b']' | b' ' | b'\t' | b'\n' | b'\r')) {
                j += 1;
            }
            Some(j)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn members_keep_the_text_of_every_value() {
        let line = r#" { "cmd" : "navigate", "target": {"x_m": 1, "y\"m": [2, "}"]}, "id": -1.5e400 , "cmd":"x"} "#;
        let m = members(line).unwrap();
        let keys: Vec<&str> = m.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(keys, ["cmd", "target", "id", "cmd"]);
        assert_eq!(m[1].1, r#"{"x_m": 1, "y\"m": [2, "}"]}"#);
        assert_eq!(m[2].1, "-1.5e400");
        assert_eq!(members("{}").unwrap(), vec![]);
        assert_eq!(members("[1]"), None);
        assert_eq!(members(r#"{"a":"#), None);
    }
}
