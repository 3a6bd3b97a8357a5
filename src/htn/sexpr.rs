//! S-expressions as SHOP files write them, read the way the Lisp reader
//! reads them: symbols and variables (`?x`) are case-insensitive (folded to
//! lower case; `|Name|` keeps its case), numbers include Lisp's exponent
//! markers (`0.01L0`, `1d3`) and ratios (`1/2`), `'x` is `(quote x)`,
//! `#'f` is the function name `f`, strings, lists and dotted tails
//! `(a . b)`, `;` and `#| ... |#` comments. Backquote and comma (Lisp
//! templates evaluated at run time) are refused. Every node keeps its line
//! and column so later stages can name where an error is.

use std::fmt;

/// A position in the source text (1-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Pos {
    pub line: u32,
    pub col: u32,
}

impl fmt::Display for Pos {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}, column {}", self.line, self.col)
    }
}

/// One node of an s-expression.
#[derive(Debug, Clone, PartialEq)]
pub enum Sx {
    /// A symbol (also keywords such as `:method` and `!operator` names).
    Sym(String),
    /// A variable, `?x`, stored without the `?`.
    Var(String),
    Num(f64),
    /// A list; `tail` is the dotted tail of `(a b . c)`.
    List(Vec<Node>, Option<Box<Node>>),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    pub sx: Sx,
    pub pos: Pos,
}

impl Node {
    /// The items of a proper list (no dotted tail); `nil` is the empty list.
    pub fn items(&self) -> Option<&[Node]> {
        match &self.sx {
            Sx::List(items, None) => Some(items),
            Sx::Sym(s) if s.eq_ignore_ascii_case("nil") => Some(&[]),
            _ => None,
        }
    }

    /// The symbol, if this node is one.
    pub fn sym(&self) -> Option<&str> {
        match &self.sx {
            Sx::Sym(s) => Some(s),
            _ => None,
        }
    }

    /// True if the node is the given symbol or keyword (case-insensitive).
    pub fn is_sym(&self, name: &str) -> bool {
        self.sym().is_some_and(|s| s.eq_ignore_ascii_case(name))
    }
}

impl fmt::Display for Node {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.sx {
            Sx::Sym(s) => write!(f, "{s}"),
            Sx::Var(v) => write!(f, "?{v}"),
            Sx::Num(n) => write!(f, "{n}"),
            Sx::List(items, tail) => {
                write!(f, "(")?;
                for (i, it) in items.iter().enumerate() {
                    if i > 0 {
                        write!(f, " ")?;
                    }
                    write!(f, "{it}")?;
                }
                if let Some(t) = tail {
                    write!(f, " . {t}")?;
                }
                write!(f, ")")
            }
        }
    }
}

/// A parse error: where and what.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntaxError {
    pub pos: Pos,
    pub message: String,
}

impl fmt::Display for SyntaxError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.pos, self.message)
    }
}

struct Reader<'a> {
    src: &'a [u8],
    i: usize,
    line: u32,
    col: u32,
}

/// Parses every top-level form of `text`.
pub fn parse(text: &str) -> Result<Vec<Node>, SyntaxError> {
    let mut r = Reader { src: text.as_bytes(), i: 0, line: 1, col: 1 };
    let mut out = Vec::new();
    loop {
        r.skip_blank();
        if r.i >= r.src.len() {
            return Ok(out);
        }
        out.push(r.node()?);
    }
}

impl Reader<'_> {
    fn pos(&self) -> Pos {
        Pos { line: self.line, col: self.col }
    }

    fn peek(&self) -> Option<u8> {
        self.src.get(self.i).copied()
    }

    fn bump(&mut self) {
        if self.src[self.i] == b'\n' {
            self.line += 1;
            self.col = 1;
        } else {
            self.col += 1;
        }
        self.i += 1;
    }

    fn skip_blank(&mut self) {
        while let Some(c) = self.peek() {
            if c == b';' {
                while self.peek().is_some_and(|c| c != b'\n') {
                    self.bump();
                }
            } else if c == b'#' && self.src.get(self.i + 1) == Some(&b'|') {
                while self.i < self.src.len() && !self.src[self.i..].starts_with(b"|#") {
                    self.bump();
                }
                for _ in 0..2 {
                    if self.i < self.src.len() {
                        self.bump();
                    }
                }
            } else if c.is_ascii_whitespace() {
                self.bump();
            } else {
                break;
            }
        }
    }

    fn err<T>(&self, pos: Pos, message: impl Into<String>) -> Result<T, SyntaxError> {
        Err(SyntaxError { pos, message: message.into() })
    }

    fn node(&mut self) -> Result<Node, SyntaxError> {
        self.skip_blank();
        let pos = self.pos();
        match self.peek() {
            None => self.err(pos, "unexpected end of file, expected an expression"),
            Some(b'(') => {
                self.bump();
                self.list(pos)
            }
            Some(b')') => self.err(pos, "unexpected ')'"),
            Some(b'"') => self.delimited(b'"', pos, "unterminated string"),
            Some(b'\'') => {
                self.bump();
                let inner = self.node()?;
                let q = Node { sx: Sx::Sym("quote".into()), pos };
                Ok(Node { sx: Sx::List(vec![q, inner], None), pos })
            }
            Some(b'#') if self.src.get(self.i + 1) == Some(&b'\'') => {
                // #'f: a function reference; a symbol stands for itself
                self.bump();
                self.bump();
                let inner = self.node()?;
                if inner.sym().is_some() {
                    return Ok(inner);
                }
                let f = Node { sx: Sx::Sym("function".into()), pos };
                Ok(Node { sx: Sx::List(vec![f, inner], None), pos })
            }
            Some(c @ (b'`' | b',')) => self.err(
                pos,
                format!("'{}' (a Lisp template evaluated at run time) is not supported: write the list out", c as char),
            ),
            Some(_) => self.atom(pos),
        }
    }

    fn list(&mut self, open: Pos) -> Result<Node, SyntaxError> {
        let mut items = Vec::new();
        loop {
            self.skip_blank();
            match self.peek() {
                None => return self.err(open, "unbalanced '(': no matching ')' before end of file"),
                Some(b')') => {
                    self.bump();
                    return Ok(Node { sx: Sx::List(items, None), pos: open });
                }
                Some(b'.') if self.is_lone_dot() => {
                    let dot = self.pos();
                    self.bump();
                    if items.is_empty() {
                        return self.err(dot, "a dotted tail needs at least one element before '.'");
                    }
                    let tail = self.node()?;
                    self.skip_blank();
                    if self.peek() != Some(b')') {
                        return self.err(self.pos(), "expected ')' after the dotted tail");
                    }
                    self.bump();
                    return Ok(Node { sx: Sx::List(items, Some(Box::new(tail))), pos: open });
                }
                Some(_) => items.push(self.node()?),
            }
        }
    }

    fn is_lone_dot(&self) -> bool {
        let next = self.src.get(self.i + 1).copied();
        next.is_none_or(|c| c.is_ascii_whitespace() || c == b'(' || c == b')')
    }

    /// A string or a `|symbol|`: the text up to the closing `close`, as it is.
    fn delimited(&mut self, close: u8, pos: Pos, unterminated: &str) -> Result<Node, SyntaxError> {
        self.bump();
        let start = self.i;
        while self.peek().is_some_and(|c| c != close) {
            self.bump();
        }
        if self.peek().is_none() {
            return self.err(pos, unterminated);
        }
        let s = String::from_utf8_lossy(&self.src[start..self.i]).into_owned();
        self.bump();
        Ok(Node { sx: Sx::Sym(s), pos })
    }

    fn atom(&mut self, pos: Pos) -> Result<Node, SyntaxError> {
        if self.peek() == Some(b'|') {
            return self.delimited(b'|', pos, "unterminated |symbol|");
        }
        let start = self.i;
        while let Some(c) = self.peek() {
            if c.is_ascii_whitespace() || c == b'(' || c == b')' || c == b';' || c == b'"' {
                break;
            }
            self.bump();
        }
        let raw = std::str::from_utf8(&self.src[start..self.i])
            .map_err(|_| SyntaxError { pos, message: "invalid UTF-8 in a symbol".into() })?;
        let lower = raw.to_ascii_lowercase();
        let text = lower.as_str();
        if let Some(v) = text.strip_prefix('?') {
            if v.is_empty() {
                return self.err(pos, "a variable needs a name after '?'");
            }
            return Ok(Node { sx: Sx::Var(v.to_string()), pos });
        }
        let numeric = text.starts_with(|c: char| c.is_ascii_digit())
            || (text.len() > 1
                && text.starts_with(['-', '+', '.'])
                && text[1..].starts_with(|c: char| c.is_ascii_digit()));
        if numeric {
            // what does not read as a number is a symbol, as in Lisp (`1+`)
            if let Some(n) = lisp_number(text) {
                return Ok(Node { sx: Sx::Num(n), pos });
            }
        }
        Ok(Node { sx: Sx::Sym(text.to_string()), pos })
    }
}

/// A Lisp number: an integer, a ratio `n/d`, or a float whose exponent
/// marker may be any of Lisp's (`e s f d l`: `0.01l0`, `1d3`).
fn lisp_number(text: &str) -> Option<f64> {
    if let Some((n, d)) = text.split_once('/') {
        let (n, d) = (n.parse::<i64>().ok()?, d.parse::<i64>().ok()?);
        return (d != 0).then(|| n as f64 / d as f64);
    }
    let t: String = text.chars().map(|c| if matches!(c, 's' | 'f' | 'd' | 'l') { 'e' } else { c }).collect();
    t.parse::<f64>().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_lists_variables_numbers_and_dotted_tails() {
        let n = parse("; c\n(a ?x 1.5 -2 (b . ?t) nil)").unwrap();
        assert_eq!(n.len(), 1);
        assert_eq!(n[0].to_string(), "(a ?x 1.5 -2 (b . ?t) nil)");
        let items = n[0].items().unwrap();
        assert_eq!(items[2].sx, Sx::Num(1.5));
        assert_eq!(items[3].sx, Sx::Num(-2.0));
        assert!(matches!(&items[4].sx, Sx::List(_, Some(_))));
        assert_eq!(items[5].items().unwrap().len(), 0);
    }

    #[test]
    fn errors_carry_line_and_column() {
        let e = parse("(a\n  (b c)\n  (d").unwrap_err();
        assert_eq!(e.pos, Pos { line: 3, col: 3 });
        let e = parse("(a))").unwrap_err();
        assert_eq!(e.pos, Pos { line: 1, col: 4 });
        assert!(e.to_string().contains("line 1, column 4"));
    }

    #[test]
    fn reads_as_the_lisp_reader_does() {
        let n = parse("(On ?X |Keep| 0.01L0 1d3 1/4 #'Equal #| block\n comment |# 'b)").unwrap();
        assert_eq!(n[0].to_string(), "(on ?x Keep 0.01 1000 0.25 equal (quote b))");
        let e = parse("(a `(b ,c))").unwrap_err();
        assert!(e.message.contains("Lisp template") && e.pos.col == 4, "{e}");
    }

    #[test]
    fn a_symbol_minus_is_not_a_number() {
        let n = parse("(- ?x 1)").unwrap();
        assert_eq!(n[0].items().unwrap()[0].sx, Sx::Sym("-".into()));
    }
}
