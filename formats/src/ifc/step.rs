//! ISO 10303-21 (STEP physical file) text: the `DATA` section parsed into entity instances,
//! and the string and real encodings the writer uses.

use super::IfcError;
use std::collections::BTreeMap;

/// One parameter of an entity instance.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Value {
    /// `#123`.
    Ref(u64),
    /// `'text'`, escapes decoded.
    Str(String),
    /// An integer or real.
    Num(f64),
    /// `.ELEMENT.`, without the dots.
    Enum(String),
    /// `$`, unset.
    Null,
    /// `*`, derived.
    Derived,
    /// `( … )`.
    List(Vec<Value>),
    /// `IFCLABEL('x')`: a typed value.
    Typed(String, Vec<Value>),
}

/// `#id = NAME(args);`, `NAME` upper-cased.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Entity {
    pub name: String,
    pub args: Vec<Value>,
}

/// Encodes `text` as a STEP string literal: `'` doubled, `\` doubled, anything outside
/// printable ASCII as `\X2\hhhh\X0\` (UTF-16 code units).
pub(crate) fn string(text: &str) -> String {
    let mut out = String::from("'");
    for c in text.chars() {
        match c {
            '\'' => out.push_str("''"),
            '\\' => out.push_str("\\\\"),
            ' '..='~' => out.push(c),
            _ => {
                out.push_str("\\X2\\");
                let mut units = [0u16; 2];
                for u in c.encode_utf16(&mut units) {
                    out.push_str(&format!("{u:04X}"));
                }
                out.push_str("\\X0\\");
            }
        }
    }
    out.push('\'');
    out
}

/// A STEP real: the shortest digits that read back to `v`, always with a decimal point.
pub(crate) fn real(v: f64) -> String {
    let s = format!("{v}");
    match s.contains('.') {
        true => s,
        false => s + ".",
    }
}

/// Parses the `DATA;` section of a STEP file into instances by id. Complex instances
/// (`#1=(A()B());`) are skipped.
pub(crate) fn parse(text: &str) -> Result<BTreeMap<u64, Entity>, IfcError> {
    let start = text.find("DATA;").ok_or(IfcError::Syntax {
        line: 1,
        reason: "no DATA; section".into(),
    })?;
    let mut p = Parser {
        s: text.as_bytes(),
        pos: start + 5,
    };
    let mut out = BTreeMap::new();
    loop {
        p.skip_space();
        if p.eat_word("ENDSEC;") {
            return Ok(out);
        }
        if !p.eat(b'#') {
            return Err(p.error("expected `#id=` or ENDSEC;"));
        }
        let id = p.number()? as u64;
        p.skip_space();
        if !p.eat(b'=') {
            return Err(p.error("expected `=`"));
        }
        p.skip_space();
        if p.peek() == Some(b'(') {
            p.list()?; // complex instance: parsed for syntax, not kept
        } else {
            let name = p.keyword();
            let args = match p.list()? {
                Value::List(args) => args,
                _ => Vec::new(),
            };
            out.insert(id, Entity { name, args });
        }
        p.skip_space();
        if !p.eat(b';') {
            return Err(p.error("expected `;` after an instance"));
        }
    }
}

struct Parser<'a> {
    s: &'a [u8],
    pos: usize,
}

impl Parser<'_> {
    fn error(&self, reason: &str) -> IfcError {
        let upto = self.s.get(..self.pos).unwrap_or(self.s);
        let line = 1 + upto.iter().filter(|&&b| b == b'\n').count();
        IfcError::Syntax {
            line,
            reason: reason.into(),
        }
    }

    fn peek(&self) -> Option<u8> {
        self.s.get(self.pos).copied()
    }

    fn eat(&mut self, b: u8) -> bool {
        let hit = self.peek() == Some(b);
        self.pos += usize::from(hit);
        hit
    }

    fn eat_word(&mut self, w: &str) -> bool {
        let hit = self
            .s
            .get(self.pos..)
            .is_some_and(|r| r.starts_with(w.as_bytes()));
        self.pos += if hit { w.len() } else { 0 };
        hit
    }

    /// Skips whitespace and `/* comments */`.
    fn skip_space(&mut self) {
        loop {
            while self.peek().is_some_and(|b| b.is_ascii_whitespace()) {
                self.pos += 1;
            }
            if !self.eat_word("/*") {
                return;
            }
            while self.peek().is_some() && !self.eat_word("*/") {
                self.pos += 1;
            }
        }
    }

    fn keyword(&mut self) -> String {
        let start = self.pos;
        while self
            .peek()
            .is_some_and(|b| b.is_ascii_alphanumeric() || b == b'_')
        {
            self.pos += 1;
        }
        String::from_utf8_lossy(&self.s[start..self.pos]).to_ascii_uppercase()
    }

    fn number(&mut self) -> Result<f64, IfcError> {
        let start = self.pos;
        while self
            .peek()
            .is_some_and(|b| b.is_ascii_digit() || b"+-.Ee".contains(&b))
        {
            self.pos += 1;
        }
        let token = std::str::from_utf8(&self.s[start..self.pos]).unwrap_or_default();
        token
            .parse()
            .map_err(|_| self.error(&format!("bad number `{token}`")))
    }

    /// `( value, value … )`.
    fn list(&mut self) -> Result<Value, IfcError> {
        if !self.eat(b'(') {
            return Err(self.error("expected `(`"));
        }
        let mut items = Vec::new();
        loop {
            self.skip_space();
            if self.eat(b')') {
                return Ok(Value::List(items));
            }
            if !items.is_empty() && !self.eat(b',') {
                // A complex instance lists `NAME(...)` parts without commas.
                if !self.peek().is_some_and(|b| b.is_ascii_alphabetic()) {
                    return Err(self.error("expected `,` or `)`"));
                }
            }
            self.skip_space();
            items.push(self.value()?);
        }
    }

    fn value(&mut self) -> Result<Value, IfcError> {
        match self.peek() {
            Some(b'#') => {
                self.pos += 1;
                Ok(Value::Ref(self.number()? as u64))
            }
            Some(b'\'') => self.quoted().map(Value::Str),
            Some(b'$') => {
                self.pos += 1;
                Ok(Value::Null)
            }
            Some(b'*') => {
                self.pos += 1;
                Ok(Value::Derived)
            }
            Some(b'(') => self.list(),
            Some(b'.') => {
                self.pos += 1;
                let name = self.keyword();
                match self.eat(b'.') {
                    true => Ok(Value::Enum(name)),
                    false => Err(self.error("unterminated enumeration")),
                }
            }
            Some(b) if b.is_ascii_digit() || b == b'-' || b == b'+' => {
                self.number().map(Value::Num)
            }
            Some(b) if b.is_ascii_alphabetic() => {
                let name = self.keyword();
                self.skip_space();
                match self.list()? {
                    Value::List(args) => Ok(Value::Typed(name, args)),
                    _ => Err(self.error("expected typed value")),
                }
            }
            _ => Err(self.error("expected a value")),
        }
    }

    /// A string literal with `''`, `\\`, `\X\hh`, `\X2\…\X0\` and `\X4\…\X0\` decoded.
    fn quoted(&mut self) -> Result<String, IfcError> {
        self.pos += 1;
        let start = self.pos;
        loop {
            match self.peek() {
                None => return Err(self.error("unterminated string")),
                Some(b'\'') if self.s.get(self.pos + 1) == Some(&b'\'') => self.pos += 2,
                Some(b'\'') => break,
                Some(_) => self.pos += 1,
            }
        }
        let raw = String::from_utf8_lossy(&self.s[start..self.pos]).into_owned();
        self.pos += 1;
        decode_string(&raw.replace("''", "'")).ok_or_else(|| self.error("bad string escape"))
    }
}

/// Decodes the backslash escapes of a STEP string body.
fn decode_string(raw: &str) -> Option<String> {
    let mut out = String::new();
    let mut rest = raw;
    while let Some(i) = rest.find('\\') {
        out.push_str(&rest[..i]);
        rest = &rest[i..];
        let hex_units = |body: &str, width: usize| -> Option<Vec<u32>> {
            (0..body.len() / width)
                .map(|k| u32::from_str_radix(body.get(k * width..(k + 1) * width)?, 16).ok())
                .collect()
        };
        if let Some(tail) = rest.strip_prefix("\\\\") {
            out.push('\\');
            rest = tail;
        } else if let Some(tail) = rest.strip_prefix("\\X2\\").or(rest.strip_prefix("\\X4\\")) {
            let width = if rest.starts_with("\\X2\\") { 4 } else { 8 };
            let end = tail.find("\\X0\\")?;
            let units = hex_units(&tail[..end], width)?;
            match width {
                4 => out.extend(
                    char::decode_utf16(units.iter().map(|&u| u as u16))
                        .map(|c| c.unwrap_or('\u{fffd}')),
                ),
                _ => out.extend(
                    units
                        .iter()
                        .map(|&u| char::from_u32(u).unwrap_or('\u{fffd}')),
                ),
            }
            rest = &tail[end + 4..];
        } else if let Some(tail) = rest.strip_prefix("\\X\\") {
            let byte = u32::from_str_radix(tail.get(..2)?, 16).ok()?;
            out.push(char::from_u32(byte)?);
            rest = &tail[2..];
        } else {
            out.push('\\');
            rest = &rest[1..];
        }
    }
    out.push_str(rest);
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strings_and_reals_round_trip() {
        let text = "Stütze 'A1' \\ 柱 🏗";
        let encoded = string(text);
        assert_eq!(
            encoded,
            "'St\\X2\\00FC\\X0\\tze ''A1'' \\\\ \\X2\\67F1\\X0\\ \\X2\\D83CDFD7\\X0\\'"
        );
        let file = format!(
            "DATA;\n#1=IFCX({encoded},{},{},.T.,$,*,(#2,3),IFCLABEL('x'));\nENDSEC;",
            real(3.0),
            real(-0.1)
        );
        let parsed = parse(&file).expect("parses");
        let args = &parsed[&1].args;
        assert_eq!(args[0], Value::Str(text.into()));
        assert_eq!(args[1..3], [Value::Num(3.0), Value::Num(-0.1)]);
        assert_eq!(args[3], Value::Enum("T".into()));
        assert_eq!(args[6], Value::List(vec![Value::Ref(2), Value::Num(3.0)]));
        assert_eq!(
            args[7],
            Value::Typed("IFCLABEL".into(), vec![Value::Str("x".into())])
        );
        assert_eq!(real(1e-5), "0.00001");
        assert_eq!(decode_string("caf\\X\\E9").as_deref(), Some("café"));
    }

    #[test]
    fn other_entities_comments_and_complex_instances_are_tolerated() {
        let file = "HEADER;ENDSEC;\nDATA;\n/* c */ #10= IFCWALL('x',$,$);\n\
                    #11=(IFCA(1.)IFCB(#10));\n#12 = ifcdoor( 2 , 1.5E-3 );\nENDSEC;";
        let parsed = parse(file).expect("parses");
        assert_eq!(parsed.len(), 2);
        assert_eq!(parsed[&12].name, "IFCDOOR");
        assert_eq!(parsed[&12].args[1], Value::Num(0.0015));
        let e = parse("DATA;\n#1=IFCX(1,\n2;\nENDSEC;");
        assert!(matches!(e, Err(IfcError::Syntax { line: 3, .. })), "{e:?}");
    }
}
