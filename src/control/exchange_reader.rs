//! The fast path of [`super::AutomatonFile::parse_automaton`]: the exchange
//! format read straight into Σ by a scanner that knows its fields, for the
//! large files of a fleet's merged Σ (100,000 states, 80 MB and more).
//!
//! It reads the fields in any order, with any whitespace, strict JSON
//! grammar; strings with escapes are decoded by serde_json. State keys are
//! interned once in a table of their own (a multiplicative hash, the keys
//! being the file's, not an adversary's), and when `"states"` comes before
//! `"transitions"` (as every file robel writes) the transitions are cut in
//! two at an entry boundary and parsed on two threads, the first thread
//! checking that the cut is a real boundary (it must land on it exactly) and
//! parsing everything itself otherwise.
//!
//! It gives up — `None`, never a wrong automaton — on anything it does not
//! accept exactly as serde_json would (a syntax error, an escaped field name,
//! transitions before states, a bad entry): the caller then runs the serde
//! parse, which either builds Σ or reports the error with the file, line
//! and column, or the entry. The two give the same Σ on every file both accept.

use std::borrow::Cow;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use super::{Automaton, ModalityId, StateId, Successor};

/// Below this many bytes of transitions one thread parses them all.
const SPLIT_BYTES: usize = 1 << 20;

/// Σ, its goals and F, or `None` when the serde parse must decide.
pub(super) fn read_fast(text: &str, threads: usize) -> Option<(Automaton, Vec<StateId>, f64)> {
    read_fast_splitting(text, threads, SPLIT_BYTES)
}

/// [`read_fast`], splitting transitions of at least `split_bytes` bytes.
fn read_fast_splitting(text: &str, threads: usize, split_bytes: usize) -> Option<(Automaton, Vec<StateId>, f64)> {
    let mut c = Cursor { text, bytes: text.as_bytes(), pos: 0 };
    let mut modalities: Option<Vec<String>> = None;
    let mut states: Option<Vec<Cow<'_, str>>> = None;
    let mut goals: Option<Vec<Cow<'_, str>>> = None;
    let mut failure_cost: Option<f64> = None;
    let mut journal_seq_seen = false;
    let mut sigma: Option<(Automaton, KeyTable)> = None;
    let mut transitions_seen = false;
    c.ws();
    c.byte(b'{')?;
    c.ws();
    if !c.eat(b'}') {
        loop {
            let key = c.key()?;
            c.ws();
            c.byte(b':')?;
            c.ws();
            match key {
                "modalities" if modalities.is_none() => {
                    modalities = Some(c.strings()?.into_iter().map(Cow::into_owned).collect());
                }
                "states" if states.is_none() => states = Some(c.strings()?),
                "goals" if goals.is_none() => goals = Some(c.strings()?),
                "failure_cost" if failure_cost.is_none() => failure_cost = Some(c.number()?),
                "journal_seq" if !journal_seq_seen => {
                    journal_seq_seen = true;
                    if !c.literal(b"null") {
                        c.count()?;
                    }
                }
                "transitions" if !transitions_seen => {
                    transitions_seen = true;
                    // Σ's states must be known to resolve the entries' keys
                    let (s, table) = sigma.insert(new_sigma(modalities.as_ref()?, states.as_ref()?, failure_cost?)?);
                    let entries = c.transitions(table, s, threads, split_bytes)?;
                    for e in entries {
                        let to = Successor::from_parts(e.to, e.arrived).ok()?;
                        s.add_ids(e.from, e.modality, to, e.count, e.cost).ok()?;
                    }
                }
                _ => return None,
            }
            c.ws();
            if c.eat(b'}') {
                break;
            }
            c.byte(b',')?;
            c.ws();
        }
    }
    c.ws();
    if c.pos != c.bytes.len() || !transitions_seen {
        return None;
    }
    let (sigma, table) = sigma?;
    let goals = goals.unwrap_or_default().iter().map(|g| table.get(g)).collect::<Option<Vec<_>>>()?;
    let failure_cost = failure_cost?;
    Some((sigma, goals, failure_cost))
}

/// Σ with the file's modalities and states (none yet with an outcome), and the key table.
fn new_sigma(modalities: &[String], states: &[Cow<'_, str>], failure_cost: f64) -> Option<(Automaton, KeyTable)> {
    if !(failure_cost.is_finite() && failure_cost > 0.0) {
        return None;
    }
    let mut sigma = Automaton::new(modalities.to_vec()).ok()?;
    let mut table = KeyTable::with_capacity(states.len());
    for (i, s) in states.iter().enumerate() {
        if table.0.insert(s.as_ref().into(), i as StateId).is_some() {
            return None; // listed twice
        }
        sigma.ensure_state(s).ok()?;
    }
    Some((sigma, table))
}

/// A field name of at most 8 bytes as a little-endian word (zero-padded).
#[inline]
fn field_word(key: &str) -> Option<u64> {
    let bytes = key.as_bytes();
    if bytes.len() > 8 {
        return None;
    }
    let mut word = [0u8; 8];
    word[..bytes.len()].copy_from_slice(bytes);
    Some(u64::from_le_bytes(word))
}

const fn word_of(name: &[u8]) -> u64 {
    let mut word = 0u64;
    let mut i = 0;
    while i < name.len() {
        word |= (name[i] as u64) << (8 * i);
        i += 1;
    }
    word
}

const FROM: u64 = word_of(b"from");
const MODALITY: u64 = word_of(b"modality");
const TO: u64 = word_of(b"to");
const ARRIVED: u64 = word_of(b"arrived");
const COUNT: u64 = word_of(b"count");
const COST: u64 = word_of(b"cost");

/// One transition entry with its keys resolved.
#[derive(Debug, Clone, Copy)]
struct Entry {
    from: StateId,
    modality: ModalityId,
    to: Option<StateId>,
    arrived: bool,
    count: u64,
    cost: f64,
}

/// State key → id.
struct KeyTable(HashMap<Box<str>, StateId, BuildHasherDefault<KeyHasher>>);

impl KeyTable {
    fn with_capacity(n: usize) -> Self {
        Self(HashMap::with_capacity_and_hasher(n, BuildHasherDefault::default()))
    }

    fn get(&self, key: &str) -> Option<StateId> {
        self.0.get(key).copied()
    }
}

/// A multiplicative hash over 8-byte words (FxHash's), finished by
/// MurmurHash3's mixer so that the low bits the table indexes by depend on
/// every byte: fast on short keys.
#[derive(Default)]
struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn write(&mut self, bytes: &[u8]) {
        let mut chunks = bytes.chunks_exact(8);
        for chunk in &mut chunks {
            self.add(u64::from_le_bytes(chunk.try_into().expect("8 bytes")));
        }
        let rest = chunks.remainder();
        if !rest.is_empty() {
            let mut word = [0u8; 8];
            word[..rest.len()].copy_from_slice(rest);
            self.add(u64::from_le_bytes(word));
        }
    }

    fn write_u8(&mut self, b: u8) {
        self.add(b as u64);
    }

    fn finish(&self) -> u64 {
        let mut h = self.0;
        h ^= h >> 33;
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^= h >> 33;
        h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
        h ^ (h >> 33)
    }
}

impl KeyHasher {
    #[inline]
    fn add(&mut self, word: u64) {
        self.0 = (self.0.rotate_left(5) ^ word).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
}

/// A position in the text.
#[derive(Clone)]
struct Cursor<'a> {
    text: &'a str,
    /// `text` as bytes.
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    #[inline]
    fn ws(&mut self) {
        while let Some(b' ' | b'\n' | b'\r' | b'\t') = self.bytes.get(self.pos) {
            self.pos += 1;
        }
    }

    #[inline]
    fn eat(&mut self, b: u8) -> bool {
        if self.bytes.get(self.pos) == Some(&b) {
            self.pos += 1;
            true
        } else {
            false
        }
    }

    #[inline]
    fn byte(&mut self, b: u8) -> Option<()> {
        self.eat(b).then_some(())
    }

    fn literal(&mut self, word: &[u8]) -> bool {
        if self.bytes[self.pos..].starts_with(word) {
            self.pos += word.len();
            true
        } else {
            false
        }
    }

    /// A JSON string; escapes decoded by serde_json.
    #[inline]
    fn string(&mut self) -> Option<Cow<'a, str>> {
        self.byte(b'"')?;
        let start = self.pos;
        let mut escaped = false;
        loop {
            self.skip_plain_words();
            match *self.bytes.get(self.pos)? {
                b'"' => break,
                b'\\' => {
                    escaped = true;
                    self.pos += 2;
                }
                0..0x20 => return None,
                _ => self.pos += 1,
            }
        }
        // between two ASCII quotes: on character boundaries
        let raw = self.text.get(start..self.pos)?;
        self.pos += 1;
        if escaped {
            serde_json::from_str::<String>(self.text.get(start - 1..self.pos)?).ok().map(Cow::Owned)
        } else {
            Some(Cow::Borrowed(raw))
        }
    }

    /// Skips whole 8-byte words without a quote, a backslash or a control character.
    #[inline]
    fn skip_plain_words(&mut self) {
        const ONES: u64 = 0x0101_0101_0101_0101;
        const HIGHS: u64 = 0x8080_8080_8080_8080;
        let zero_byte = |v: u64| v.wrapping_sub(ONES) & !v & HIGHS;
        while let Some(word) = self.bytes.get(self.pos..self.pos + 8) {
            let w = u64::from_le_bytes(word.try_into().expect("8 bytes"));
            // a byte below 0x20, or equal to '"' or '\\'
            let special = (w.wrapping_sub(ONES * 0x20) & !w & HIGHS)
                | zero_byte(w ^ (ONES * b'"' as u64))
                | zero_byte(w ^ (ONES * b'\\' as u64));
            if special != 0 {
                return;
            }
            self.pos += 8;
        }
    }

    /// An object key, which must be written without escapes.
    #[inline]
    fn key(&mut self) -> Option<&'a str> {
        match self.string()? {
            Cow::Borrowed(k) => Some(k),
            Cow::Owned(_) => None,
        }
    }

    fn strings(&mut self) -> Option<Vec<Cow<'a, str>>> {
        self.byte(b'[')?;
        self.ws();
        let mut out = Vec::new();
        if self.eat(b']') {
            return Some(out);
        }
        loop {
            out.push(self.string()?);
            self.ws();
            if self.eat(b']') {
                return Some(out);
            }
            self.byte(b',')?;
            self.ws();
        }
    }

    /// A finite JSON number as f64 (correctly rounded, as serde_json's `float_roundtrip`).
    #[inline]
    fn number(&mut self) -> Option<f64> {
        let start = self.pos;
        self.eat(b'-');
        match self.bytes.get(self.pos)? {
            b'0' => self.pos += 1,
            b'1'..=b'9' => self.digits(),
            _ => return None,
        }
        if self.eat(b'.') {
            self.some_digits()?;
        }
        if let Some(b'e' | b'E') = self.bytes.get(self.pos) {
            self.pos += 1;
            if let Some(b'+' | b'-') = self.bytes.get(self.pos) {
                self.pos += 1;
            }
            self.some_digits()?;
        }
        self.text[start..self.pos].parse::<f64>().ok().filter(|x| x.is_finite())
    }

    /// A non-negative JSON integer that fits in u64.
    #[inline]
    fn count(&mut self) -> Option<u64> {
        let start = self.pos;
        match self.bytes.get(self.pos)? {
            b'0' => self.pos += 1,
            b'1'..=b'9' => self.digits(),
            _ => return None,
        }
        if let Some(b'.' | b'e' | b'E') = self.bytes.get(self.pos) {
            return None;
        }
        let mut n: u64 = 0;
        for &d in &self.bytes[start..self.pos] {
            n = n.checked_mul(10)?.checked_add((d - b'0') as u64)?;
        }
        Some(n)
    }

    #[inline]
    fn digits(&mut self) {
        while let Some(b'0'..=b'9') = self.bytes.get(self.pos) {
            self.pos += 1;
        }
    }

    fn some_digits(&mut self) -> Option<()> {
        let start = self.pos;
        self.digits();
        (self.pos > start).then_some(())
    }

    /// One transition entry (fields in any order, each once).
    fn entry(&mut self, table: &KeyTable, sigma: &Automaton) -> Option<Entry> {
        self.byte(b'{')?;
        self.ws();
        let (mut from, mut modality, mut to, mut arrived, mut count, mut cost) = (None, None, None, None, None, None);
        loop {
            let key = self.key()?;
            self.ws();
            self.byte(b':')?;
            self.ws();
            // the field names as words: no string comparison per field
            match field_word(key)? {
                FROM if from.is_none() => from = Some(table.get(&self.string()?)?),
                MODALITY if modality.is_none() => modality = Some(sigma.modality_id(&self.string()?)?),
                TO if to.is_none() => {
                    to = Some(if self.literal(b"null") { None } else { Some(table.get(&self.string()?)?) })
                }
                ARRIVED if arrived.is_none() => {
                    arrived = Some(if self.literal(b"true") {
                        true
                    } else if self.literal(b"false") {
                        false
                    } else {
                        return None;
                    })
                }
                COUNT if count.is_none() => count = Some(self.count()?),
                COST if cost.is_none() => cost = Some(self.number()?),
                _ => return None,
            }
            self.ws();
            if self.eat(b'}') {
                break;
            }
            self.byte(b',')?;
            self.ws();
        }
        Some(Entry {
            from: from?,
            modality: modality?,
            to: to?,
            arrived: arrived.unwrap_or(false),
            count: count?,
            cost: cost?,
        })
    }

    /// Entries from here (the start of one, or the closing bracket) until the
    /// array's end, or until the next entry would start at `stop`: the
    /// entries, and whether `stop` was met.
    fn entries_until(
        &mut self,
        stop: usize,
        table: &KeyTable,
        sigma: &Automaton,
        out: &mut Vec<Entry>,
    ) -> Option<bool> {
        if self.eat(b']') {
            return Some(false);
        }
        loop {
            out.push(self.entry(table, sigma)?);
            self.ws();
            if self.eat(b']') {
                return Some(false);
            }
            self.byte(b',')?;
            self.ws();
            if self.pos == stop {
                return Some(true);
            }
        }
    }

    /// The transitions array, on two threads when it is large.
    fn transitions(
        &mut self,
        table: &KeyTable,
        sigma: &Automaton,
        threads: usize,
        split_bytes: usize,
    ) -> Option<Vec<Entry>> {
        self.byte(b'[')?;
        self.ws();
        let rest = self.bytes.len() - self.pos;
        let mut first = Vec::with_capacity(rest / 100);
        let cut = (threads > 1 && rest >= split_bytes).then(|| self.likely_entry_start(self.pos + rest / 2)).flatten();
        let Some(cut) = cut else {
            self.entries_until(usize::MAX, table, sigma, &mut first)?;
            return Some(first);
        };
        let mut second_cursor = Cursor { pos: cut, ..self.clone() };
        let (met, second) = std::thread::scope(|scope| {
            let second = scope.spawn(move || {
                let mut out = Vec::with_capacity(rest / 200);
                let ended = second_cursor.entries_until(usize::MAX, table, sigma, &mut out).map(|_| out);
                (ended, second_cursor.pos)
            });
            let met = self.entries_until(cut, table, sigma, &mut first);
            (met, second.join().expect("a parse thread panicked"))
        });
        // met: the cut was an entry boundary, the second half is the array's rest;
        // otherwise the first thread passed the cut and read the whole array
        if met? {
            let (entries, end) = second;
            first.extend(entries?);
            self.pos = end;
        }
        Some(first)
    }

    /// The first position at or after `from` that looks like an entry's
    /// start: `{` after `}` and `,` (with whitespace). A guess, checked by
    /// the thread that parses up to it.
    fn likely_entry_start(&self, from: usize) -> Option<usize> {
        let b = self.bytes;
        let mut i = from;
        while i < b.len() {
            if b[i] == b'}' {
                let mut j = i + 1;
                while let Some(b' ' | b'\n' | b'\r' | b'\t') = b.get(j) {
                    j += 1;
                }
                if b.get(j) == Some(&b',') {
                    j += 1;
                    while let Some(b' ' | b'\n' | b'\r' | b'\t') = b.get(j) {
                        j += 1;
                    }
                    if b.get(j) == Some(&b'{') {
                        return Some(j);
                    }
                }
            }
            i += 1;
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::synthetic_generic::{generic_automaton, GenericSpec};
    use crate::control::AutomatonFile;
    use crate::rng::Rng;
    use std::path::Path;

    fn serde_parse(text: &str) -> crate::Result<(Automaton, Vec<StateId>, f64)> {
        AutomatonFile::parse(Path::new("x.json"), text)
            .and_then(|f| Ok((f.to_automaton(Path::new("x.json"))?, f.goals.clone(), f.failure_cost)))
            .map(|(sigma, goals, fc)| {
                let ids = goals.iter().map(|g| sigma.state_id(g).unwrap()).collect();
                (sigma, ids, fc)
            })
    }

    #[test]
    fn a_large_file_reads_the_same_on_one_or_two_threads_as_with_serde() {
        let spec = GenericSpec { states: 8000, ..GenericSpec::default() };
        let g = generic_automaton(&spec, &mut Rng::new(2, 0)).unwrap();
        let goals: Vec<String> = g.goals.iter().map(|&s| g.sigma.state(s).key.clone()).collect();
        let text = serde_json::to_string(&AutomatonFile::from_automaton(&g.sigma, &goals, 300.0)).unwrap();
        assert!(text.len() > 2 * SPLIT_BYTES, "{}", text.len());
        let expected = serde_parse(&text).unwrap();
        for threads in [1, 2] {
            let (sigma, goals, f) = read_fast(&text, threads).expect("the fast path reads robel's own files");
            assert_eq!(sigma, expected.0);
            assert_eq!((goals, f), (expected.1.clone(), expected.2));
        }
        // pretty-printed, fields reordered: still read
        let pretty = serde_json::to_string_pretty(&serde_json::from_str::<serde_json::Value>(&text).unwrap()).unwrap();
        assert_eq!(read_fast(&pretty, 2).expect("pretty").0, expected.0);
    }

    #[test]
    fn escapes_and_odd_layouts_agree_with_serde_or_give_way() {
        let base = r#"{"modalities": ["M1", "M2"], "states": ["s", "t\"q},{", "g\u00e9"], "goals": ["g\u00e9"],
            "failure_cost": 1e1, "journal_seq": 4,
            "transitions": [{"cost": 1.5, "count": 2, "to": "t\"q},{", "modality": "M1", "from": "s"},
                            {"from": "t\"q},{", "modality": "M2", "to": "géz", "count": 1, "cost": 3},
                            {"from": "s", "modality": "M2", "to": null, "arrived": false, "count": 1, "cost": 2},
                            {"from": "s", "modality": "M1", "to": null, "arrived": true, "count": 10, "cost": 0.25}]}"#
            .replace("géz", "g\\u00e9");
        let expected = serde_parse(&base).unwrap();
        let (sigma, goals, f) = read_fast(&base, 2).unwrap();
        assert_eq!((sigma, goals, f), expected);
        // everything serde refuses, the fast path refuses too (the serde parse then names the error)
        for bad in [
            base.replace(r#""count": 2"#, r#""count": 2.0"#),
            base.replace(r#""count": 2"#, r#""count": -2"#),
            base.replace(r#""cost": 1.5"#, r#""cost": 01.5"#),
            base.replace(r#""cost": 1.5"#, r#""cost": 1e999"#),
            base.replace(r#""cost": 1.5"#, r#""cost": 1."#),
            base.replace(r#""to": null, "arrived": true"#, r#""to": "s", "arrived": true"#),
            base.replace(r#""modality": "M2", "to": null"#, r#""modality": "M3", "to": null"#),
            base.replace(r#""to": null, "arrived": false, "#, ""),
            base.replace(r#""count": 1, "cost": 2"#, r#""count": 0, "cost": 2"#),
            base.replace(r#""journal_seq": 4"#, r#""journal": 4"#),
            base.replace(r#""from": "s", "modality": "M2""#, r#""from": "s", "from": "s", "modality": "M2""#),
            base.replace(r#"["s", "#, r#"["s", "s", "#),
            base.clone() + "x",
            base.replace("\"transitions\"", "\"tr\\u0061nsitions\""),
        ] {
            let fast = read_fast(&bad, 2);
            match serde_parse(&bad) {
                Err(_) => assert!(fast.is_none(), "accepted what serde refuses: {bad}"),
                // the fast path may give way (the serde parse then reads it): never a different Σ
                Ok(e) => assert!(fast.is_none_or(|x| x.0 == e.0), "{bad}"),
            }
        }
        // keys that look like an entry boundary, cut on two threads: the same Σ
        let mut many = base.clone();
        let entry = r#"{"from": "t\"q},{", "modality": "M1", "to": "t\"q},{", "count": 1, "cost": 1}"#;
        let at = many.rfind(']').unwrap();
        many.insert_str(at, &format!(", {}", vec![entry; 50].join(", ")));
        let expected = serde_parse(&many).unwrap();
        for split in [0, 1, many.len()] {
            assert_eq!(read_fast_splitting(&many, 2, split).map(|x| x.0), Some(expected.0.clone()), "{split}");
        }
        // transitions before states: the serde parse reads it
        let reordered = r#"{"transitions": [], "modalities": ["M1"], "states": ["s"], "failure_cost": 5}"#;
        assert!(read_fast(reordered, 1).is_none());
        assert!(serde_parse(reordered).is_ok());
    }
}
