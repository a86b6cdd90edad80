//! A strict JSON reader for scenarios (RFC 8259 grammar).
//!
//! `serde_json` keeps the last of duplicate keys, reads `1e-400` as 0 and
//! recurses once per nesting level; a scenario needs each of those to be an
//! error that names the field. This reader builds the same
//! [`serde_json::Value`] (numbers correctly rounded, as `float_roundtrip`
//! does) and refuses them; its recursion is bounded by [`MAX_NESTING`], so
//! no input can exhaust the stack.

use serde_json::{Map, Number, Value};

use super::ScenarioError;

use super::text::{NAME_CHARS, clip, clip_to};

/// The deepest nesting of objects and arrays read. A scenario needs 4
/// (`drive.points[i][j]` inside the top level); the rest is headroom.
pub const MAX_NESTING: usize = 32;

/// One step of the path from the top level to a value.
#[derive(Debug, Clone)]
enum Step {
    Key(String),
    Index(usize),
}

/// A container being read, with the key its value will be stored under.
enum Open {
    Object(Map<String, Value>, Option<String>),
    Array(Vec<Value>),
}

/// Parses `text` as one JSON value; a refused value's message gives its position.
pub fn parse(text: &str) -> Result<Value, ScenarioError> {
    Reader::new(text, true).value()
}

/// As [`parse`], for a `--set` value, whose errors need no line and column.
pub(crate) fn parse_value(text: &str) -> Result<Value, ScenarioError> {
    Reader::new(text, false).value()
}

struct Reader<'a> {
    text: &'a str,
    positions: bool,
    pos: usize,
    stack: Vec<Open>,
    path: Vec<Step>,
}

impl<'a> Reader<'a> {
    fn new(text: &'a str, positions: bool) -> Self {
        Reader {
            text,
            positions,
            pos: 0,
            stack: Vec::new(),
            path: Vec::new(),
        }
    }

    /// 1-based line and column (in characters) of the cursor.
    fn position(&self) -> (usize, usize) {
        let before = &self.text[..self.pos.min(self.text.len())];
        let line = before.matches('\n').count() + 1;
        let column = before.chars().rev().take_while(|&c| c != '\n').count() + 1;
        (line, column)
    }

    fn bytes(&self) -> &[u8] {
        self.text.as_bytes()
    }

    fn peek(&self) -> Option<u8> {
        self.bytes().get(self.pos).copied()
    }

    fn skip_ws(&mut self) {
        while matches!(self.peek(), Some(b' ' | b'\t' | b'\n' | b'\r')) {
            self.pos += 1;
        }
    }

    /// The dotted path of the value being read, as `serde_path_to_error` writes it.
    fn field(&self) -> String {
        let mut out = String::new();
        for step in &self.path {
            match step {
                Step::Key(k) => {
                    if !out.is_empty() {
                        out.push('.');
                    }
                    out.push_str(k);
                }
                Step::Index(i) => out.push_str(&format!("[{i}]")),
            }
        }
        out
    }

    /// A grammar error at the current position.
    fn syntax(&self, what: &str) -> ScenarioError {
        let (line, column) = self.position();
        let found = match self.text[self.pos.min(self.text.len())..].chars().next() {
            None => "the end of the text".to_string(),
            Some(c) => format!("`{}`", clip(&c.to_string())),
        };
        let field = self.field();
        let at = if field.is_empty() {
            String::new()
        } else {
            format!(" (in {})", clip(&field))
        };
        ScenarioError::Json {
            message: format!("{what}, found {found}{at}"),
            line,
            column,
        }
    }

    /// A well-formed value that a scenario refuses (duplicate, nesting, range).
    fn refuse(&self, mut message: String) -> ScenarioError {
        if self.positions {
            let (line, column) = self.position();
            message.push_str(&format!(" (line {line}, column {column})"));
        }
        let field = self.field();
        ScenarioError::Field {
            field: if field.is_empty() {
                "the top level".to_string()
            } else {
                clip_to(&field, NAME_CHARS)
            },
            message,
        }
    }

    /// Reads the whole text as one value; open containers are kept on a stack.
    fn value(mut self) -> Result<Value, ScenarioError> {
        self.skip_ws();
        let mut v = self.start_value()?;
        loop {
            if self.stack.is_empty() {
                self.skip_ws();
                if self.pos < self.text.len() {
                    return Err(self.syntax("expected the end of the text after the value"));
                }
                return Ok(v);
            }
            self.store(v);
            v = self.after_element()?;
        }
    }

    /// Reads the value at the cursor up to its first scalar or empty
    /// container, which it returns; the containers opened on the way stay
    /// on the stack.
    fn start_value(&mut self) -> Result<Value, ScenarioError> {
        match self.peek() {
            Some(b'{') | Some(b'[') => {
                if self.stack.len() >= MAX_NESTING {
                    return Err(self.refuse(format!(
                        "nested deeper than {MAX_NESTING} levels of objects and arrays \
                         (a scenario needs 4)"
                    )));
                }
                let object = self.peek() == Some(b'{');
                self.pos += 1;
                self.skip_ws();
                let close = if object { b'}' } else { b']' };
                if self.peek() == Some(close) {
                    self.pos += 1;
                    return Ok(if object {
                        Value::Object(Map::new())
                    } else {
                        Value::Array(Vec::new())
                    });
                }
                if object {
                    let key = self.key()?;
                    self.stack.push(Open::Object(Map::new(), None));
                    self.enter_key(key)?;
                } else {
                    self.stack.push(Open::Array(Vec::new()));
                    self.path.push(Step::Index(0));
                }
                self.skip_ws();
                self.start_value()
            }
            Some(b'"') => Ok(Value::String(self.string()?)),
            Some(b't') => self.word("true", Value::Bool(true)),
            Some(b'f') => self.word("false", Value::Bool(false)),
            Some(b'n') => self.word("null", Value::Null),
            Some(b'-' | b'0'..=b'9') => self.number(),
            _ => Err(self.syntax("expected a value")),
        }
    }

    /// Checks `key` against the keys read so far and makes it the current one.
    fn enter_key(&mut self, key: String) -> Result<(), ScenarioError> {
        let Some(Open::Object(map, slot)) = self.stack.last_mut() else {
            unreachable!("a key is read inside an object");
        };
        if map.contains_key(&key) {
            return Err(self.refuse(format!(
                "duplicate key \"{}\" (each key may appear once)",
                clip(&key)
            )));
        }
        *slot = Some(key.clone());
        self.path.push(Step::Key(key));
        Ok(())
    }

    /// Reads `"key" :` at the cursor.
    fn key(&mut self) -> Result<String, ScenarioError> {
        if self.peek() != Some(b'"') {
            return Err(self.syntax("expected a key in double quotes"));
        }
        let key = self.string()?;
        self.skip_ws();
        if self.peek() != Some(b':') {
            return Err(self.syntax("expected `:` after the key"));
        }
        self.pos += 1;
        self.skip_ws();
        Ok(key)
    }

    /// Puts a finished value into the innermost open container.
    fn store(&mut self, v: Value) {
        match self.stack.last_mut() {
            Some(Open::Object(map, slot)) => {
                let key = slot.take().expect("a value follows its key");
                map.insert(key, v);
            }
            Some(Open::Array(items)) => items.push(v),
            None => unreachable!("store is called inside a container"),
        }
        self.path.pop();
    }

    /// After an element: `,` starts the next one, a closing bracket ends
    /// the container (returned as the finished value).
    fn after_element(&mut self) -> Result<Value, ScenarioError> {
        self.skip_ws();
        let object = matches!(self.stack.last(), Some(Open::Object(..)));
        let close = if object { b'}' } else { b']' };
        match self.peek() {
            Some(b',') => {
                self.pos += 1;
                self.skip_ws();
                if object {
                    let key = self.key()?;
                    self.enter_key(key)?;
                } else {
                    let Some(Open::Array(items)) = self.stack.last() else {
                        unreachable!("not an object, so an array");
                    };
                    self.path.push(Step::Index(items.len()));
                }
                self.skip_ws();
                self.start_value()
            }
            Some(c) if c == close => {
                self.pos += 1;
                Ok(match self.stack.pop() {
                    Some(Open::Object(map, _)) => Value::Object(map),
                    Some(Open::Array(items)) => Value::Array(items),
                    None => unreachable!("inside a container"),
                })
            }
            _ if object => Err(self.syntax("expected `,` or `}` after an object entry")),
            _ => Err(self.syntax("expected `,` or `]` after an array element")),
        }
    }

    fn word(&mut self, word: &str, v: Value) -> Result<Value, ScenarioError> {
        if self.text[self.pos..].starts_with(word) {
            self.pos += word.len();
            Ok(v)
        } else {
            Err(self.syntax("expected a value"))
        }
    }

    /// Reads a string at the cursor (on its opening quote).
    fn string(&mut self) -> Result<String, ScenarioError> {
        self.pos += 1;
        let mut out = String::new();
        loop {
            let start = self.pos;
            while let Some(c) = self.peek() {
                if c == b'"' || c == b'\\' || c < 0x20 {
                    break;
                }
                self.pos += 1;
            }
            out.push_str(&self.text[start..self.pos]);
            match self.peek() {
                Some(b'"') => {
                    self.pos += 1;
                    return Ok(out);
                }
                Some(b'\\') => {
                    self.pos += 1;
                    out.push(self.escape()?);
                }
                Some(_) => {
                    return Err(self.syntax("a control character must be escaped in a string"));
                }
                None => return Err(self.syntax("expected `\"` to end the string")),
            }
        }
    }

    /// Reads the escape after a backslash.
    fn escape(&mut self) -> Result<char, ScenarioError> {
        let c = self.peek();
        self.pos += usize::from(c.is_some());
        Ok(match c {
            Some(b'"') => '"',
            Some(b'\\') => '\\',
            Some(b'/') => '/',
            Some(b'b') => '\u{8}',
            Some(b'f') => '\u{c}',
            Some(b'n') => '\n',
            Some(b'r') => '\r',
            Some(b't') => '\t',
            Some(b'u') => return self.unicode_escape(),
            _ => {
                self.pos -= usize::from(c.is_some());
                return Err(self.syntax(
                    "expected an escape (one of \\\" \\\\ \\/ \\b \\f \\n \\r \\t \\uXXXX)",
                ));
            }
        })
    }

    fn hex4(&mut self) -> Result<u32, ScenarioError> {
        let digits = self.text.get(self.pos..self.pos + 4);
        match digits.filter(|d| d.bytes().all(|b| b.is_ascii_hexdigit())) {
            Some(d) => {
                self.pos += 4;
                Ok(u32::from_str_radix(d, 16).expect("four hex digits"))
            }
            None => Err(self.syntax("expected four hex digits after \\u")),
        }
    }

    /// `\uXXXX`, with a surrogate pair read as one character.
    fn unicode_escape(&mut self) -> Result<char, ScenarioError> {
        let hi = self.hex4()?;
        if !(0xD800..0xE000).contains(&hi) {
            return Ok(char::from_u32(hi).expect("not a surrogate"));
        }
        if hi >= 0xDC00 || !self.text[self.pos..].starts_with("\\u") {
            return Err(self.syntax("a lone UTF-16 surrogate is not a character"));
        }
        self.pos += 2;
        let lo = self.hex4()?;
        if !(0xDC00..0xE000).contains(&lo) {
            return Err(self.syntax("a lone UTF-16 surrogate is not a character"));
        }
        let c = 0x10000 + ((hi - 0xD800) << 10) + (lo - 0xDC00);
        Ok(char::from_u32(c).expect("a surrogate pair is a character"))
    }

    /// Reads a number; see [`number_value`].
    fn number(&mut self) -> Result<Value, ScenarioError> {
        let start = self.pos;
        let digits = |r: &mut Self| {
            let s = r.pos;
            while matches!(r.peek(), Some(b'0'..=b'9')) {
                r.pos += 1;
            }
            r.pos - s
        };
        if self.peek() == Some(b'-') {
            self.pos += 1;
        }
        let int_start = self.pos;
        if digits(self) == 0 {
            return Err(self.syntax("expected a digit"));
        }
        if self.text.as_bytes()[int_start] == b'0' && self.pos - int_start > 1 {
            self.pos = int_start + 1;
            return Err(self.syntax("a number may not have leading zeros"));
        }
        let mut integer = true;
        if self.peek() == Some(b'.') {
            self.pos += 1;
            integer = false;
            if digits(self) == 0 {
                return Err(self.syntax("expected a digit after the decimal point"));
            }
        }
        if matches!(self.peek(), Some(b'e' | b'E')) {
            self.pos += 1;
            integer = false;
            if matches!(self.peek(), Some(b'+' | b'-')) {
                self.pos += 1;
            }
            if digits(self) == 0 {
                return Err(self.syntax("expected a digit in the exponent"));
            }
        }
        let literal = &self.text[start..self.pos];
        number_value(literal, integer).map_err(|m| self.refuse(m))
    }
}

/// The value of a well-formed number literal: an integer where it is one
/// (so `1e3` is read by an integer field), else the correctly rounded f64.
/// A literal beyond the f64 range, or a non-zero one that rounds to 0, is
/// refused: either would be read as a different number than written.
fn number_value(literal: &str, integer: bool) -> Result<Value, String> {
    if integer {
        if let Ok(u) = literal.parse::<u64>() {
            return Ok(Value::Number(u.into()));
        }
        // `-0` is left to the float below, which keeps its sign.
        if let Ok(i) = literal.parse::<i64>()
            && i != 0
        {
            return Ok(Value::Number(i.into()));
        }
    }
    let x: f64 = literal
        .parse()
        .expect("a JSON number is a Rust float literal");
    let shown = clip(literal);
    if x.is_infinite() {
        return Err(format!(
            "{shown} is beyond the range of f64 (largest finite magnitude {:e})",
            f64::MAX
        ));
    }
    let mantissa = literal.split(['e', 'E']).next().unwrap_or(literal);
    if x == 0.0 && mantissa.bytes().any(|b| (b'1'..=b'9').contains(&b)) {
        return Err(format!(
            "{shown} is below the smallest positive f64 ({:e}) and would be read as 0; \
             write 0 if zero is meant",
            f64::from_bits(1)
        ));
    }
    // An integral float is stored as an integer, exactly (|x| < 2^63 or
    // below 2^64 when positive); -0.0 stays a float to keep its sign.
    if x.fract() == 0.0 && !(x == 0.0 && x.is_sign_negative()) {
        if (0.0..18_446_744_073_709_551_616.0).contains(&x) {
            return Ok(Value::Number((x as u64).into()));
        }
        if (-9_223_372_036_854_775_808.0..0.0).contains(&x) {
            return Ok(Value::Number((x as i64).into()));
        }
    }
    Ok(Value::Number(
        Number::from_f64(x).expect("a finite f64 is a JSON number"),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn err(text: &str) -> String {
        parse(text).expect_err(text).to_string()
    }

    #[test]
    fn reads_what_serde_json_reads() {
        let text = r#" {"a": [1, -2, 3.5e-3, true, false, null, {}, []],
                        "b": {"c": "x\"\\\/\b\f\n\r\t\u00e9\ud83d\ude00"}} "#;
        let ours = parse(text).unwrap();
        let theirs: Value = serde_json::from_str(text).unwrap();
        assert_eq!(ours, theirs);
    }

    #[test]
    fn numbers_are_correctly_rounded_and_integers_exact() {
        for lit in [
            "0.1",
            "720e-12",
            "2.083e8",
            "1.7976931348623157e308",
            "4.9e-324",
            "-0.0",
        ] {
            let ours = parse(lit).unwrap().as_f64().unwrap();
            let theirs: f64 = serde_json::from_str::<Value>(lit)
                .unwrap()
                .as_f64()
                .unwrap();
            assert_eq!(ours.to_bits(), theirs.to_bits(), "{lit}");
        }
        assert_eq!(parse("1e3").unwrap(), json!(1000));
        assert_eq!(parse("1.0").unwrap(), json!(1));
        assert_eq!(parse("-2e0").unwrap(), json!(-2));
        assert_eq!(parse("18446744073709551615").unwrap(), json!(u64::MAX));
        assert!(parse("1.5").unwrap().is_f64());
        assert!(parse("1e300").unwrap().is_f64());
    }

    #[test]
    fn refuses_duplicates_depth_and_range() {
        let e = err(r#"{"masses":{"m1":1,"m1":2}}"#);
        assert!(
            e.contains("masses") && e.contains("duplicate key \"m1\""),
            "{e}"
        );
        let deep = "[".repeat(100_000);
        let e = err(&deep);
        assert!(e.contains("nested deeper than 32"), "{e}");
        let e = err(r#"{"masses":{"m1":1e-400}}"#);
        assert!(e.contains("masses.m1") && e.contains("1e-400"), "{e}");
        let e = err(r#"{"drive":{"points":[[0,1e999]]}}"#);
        assert!(
            e.contains("drive.points[0][1]") && e.contains("1e999"),
            "{e}"
        );
        assert_eq!(parse("0e-400").unwrap(), json!(0));
    }

    #[test]
    fn syntax_errors_give_position_and_field() {
        let e = err("{\"model\": \"rigid\",\n  \"masses\": {\"m1\": }\n}");
        assert!(e.contains("line 2") && e.contains("masses.m1"), "{e}");
        for bad in [
            "",
            "{",
            "[1,]",
            "{\"a\" 1}",
            "01",
            "1.",
            "-",
            "\"\u{1}\"",
            "nul",
            "1 2",
            "\"\\ud800\"",
        ] {
            assert!(parse(bad).is_err(), "{bad:?}");
        }
    }
}
