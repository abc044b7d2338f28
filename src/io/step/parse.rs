//! ISO 10303-21 (STEP Part 21) exchange structure: syntax only.
//!
//! Contract: turns bytes into a header and a table of entity instances (simple or complex
//! multi-type), or a [`ParseError`] with the line where the text stops making sense. Handles
//! comments anywhere between tokens, strings spanning lines with '' escapes and the \X\, \X2\,
//! \X4\, \S\ and \\ encodings, `$` and `*`, enumerations, typed parameters such as
//! LENGTH_MEASURE(1.E-07), binaries, and lower-case keywords (non-conforming writers).
//! One pass over the bytes, no backtracking: a 3 MB file parses in a few tens of ms.

use std::collections::HashMap;

/// One parameter of an entity instance.
#[derive(Debug, Clone, PartialEq)]
pub enum Param {
    /// `$`
    Null,
    /// `*`
    Derived,
    /// An integer.
    Int(i64),
    /// A real.
    Real(f64),
    /// A string, decoded.
    Str(String),
    /// `.NAME.` (booleans and logicals are enumerations: T, F, U).
    Enum(String),
    /// A reference `#id`.
    Ref(u64),
    /// A list `( ... )`.
    List(Vec<Param>),
    /// A typed value such as `LENGTH_MEASURE(2.5)`.
    Typed(String, Vec<Param>),
    /// A binary literal.
    Binary(String),
}

impl Param {
    /// The number, integer or real.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Param::Real(x) => Some(*x),
            Param::Int(i) => Some(*i as f64),
            Param::Typed(_, v) if v.len() == 1 => v[0].as_f64(),
            _ => None,
        }
    }
    /// The referenced id.
    pub fn as_ref(&self) -> Option<u64> {
        match self {
            Param::Ref(r) => Some(*r),
            _ => None,
        }
    }
    /// The list's items.
    pub fn as_list(&self) -> Option<&[Param]> {
        match self {
            Param::List(v) => Some(v),
            _ => None,
        }
    }
    /// The enumeration's name.
    pub fn as_enum(&self) -> Option<&str> {
        match self {
            Param::Enum(s) => Some(s),
            _ => None,
        }
    }
    /// `.T.` or `.F.`.
    pub fn as_bool(&self) -> Option<bool> {
        match self.as_enum()? {
            "T" | "TRUE" => Some(true),
            "F" | "FALSE" => Some(false),
            _ => None,
        }
    }
    /// The string.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Param::Str(s) => Some(s),
            _ => None,
        }
    }
}

/// One entity instance; a simple instance has one part, a complex one several, in file order.
#[derive(Debug, Clone)]
pub struct RawEntity {
    /// Its `#id`.
    pub id: u64,
    /// Its parts: (entity type, parameters).
    pub parts: Vec<(String, Vec<Param>)>,
    /// The line it starts on.
    pub line: u32,
}

impl RawEntity {
    /// The parameters of the part named `name` (for complex instances), or of the only part.
    pub fn part(&self, name: &str) -> Option<&[Param]> {
        self.parts
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, p)| p.as_slice())
    }
    /// Whether one of its parts has this type.
    pub fn has(&self, name: &str) -> bool {
        self.parts.iter().any(|(n, _)| n == name)
    }
    /// The type name used in messages: the single type, or the parts joined.
    pub fn type_name(&self) -> String {
        if self.parts.len() == 1 {
            self.parts[0].0.clone()
        } else {
            format!(
                "({})",
                self.parts
                    .iter()
                    .map(|p| p.0.as_str())
                    .collect::<Vec<_>>()
                    .join(" ")
            )
        }
    }
}

/// A parsed Part 21 file.
#[derive(Debug, Default)]
pub struct StepFile {
    /// HEADER entries: (name, parameters).
    pub header: Vec<(String, Vec<Param>)>,
    /// The DATA section's instances, in file order.
    pub entities: Vec<RawEntity>,
    index: HashMap<u64, usize>,
}

impl StepFile {
    /// The instance `#id`.
    pub fn get(&self, id: u64) -> Option<&RawEntity> {
        self.index.get(&id).map(|&i| &self.entities[i])
    }
    /// The parameters of a HEADER entry.
    pub fn header_entry(&self, name: &str) -> Option<&[Param]> {
        self.header
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, p)| p.as_slice())
    }
}

/// Where and why the file is not valid Part 21.
#[derive(Debug, Clone, thiserror::Error)]
#[error("line {line}: {message}")]
pub struct ParseError {
    /// The line.
    pub line: u32,
    /// What is wrong.
    pub message: String,
}

struct Cursor<'a> {
    b: &'a [u8],
    i: usize,
    line: u32,
}

impl<'a> Cursor<'a> {
    fn err<T>(&self, message: impl Into<String>) -> Result<T, ParseError> {
        Err(ParseError {
            line: self.line,
            message: message.into(),
        })
    }

    fn skip(&mut self) -> Result<(), ParseError> {
        loop {
            while self.i < self.b.len() && self.b[self.i].is_ascii_whitespace() {
                if self.b[self.i] == b'\n' {
                    self.line += 1;
                }
                self.i += 1;
            }
            if self
                .b
                .get(self.i..)
                .is_some_and(|rest| rest.starts_with(b"/*"))
            {
                let start_line = self.line;
                self.i += 2;
                loop {
                    if self.i + 1 >= self.b.len() {
                        return Err(ParseError {
                            line: start_line,
                            message: "comment is never closed".into(),
                        });
                    }
                    if self.b[self.i] == b'*' && self.b[self.i + 1] == b'/' {
                        self.i += 2;
                        break;
                    }
                    if self.b[self.i] == b'\n' {
                        self.line += 1;
                    }
                    self.i += 1;
                }
            } else {
                return Ok(());
            }
        }
    }

    fn peek(&mut self) -> Result<Option<u8>, ParseError> {
        self.skip()?;
        Ok(self.b.get(self.i).copied())
    }

    fn expect(&mut self, c: u8) -> Result<(), ParseError> {
        match self.peek()? {
            Some(x) if x == c => {
                self.i += 1;
                Ok(())
            }
            Some(x) => self.err(format!("expected '{}', found '{}'", c as char, x as char)),
            None => self.err(format!(
                "expected '{}', found the end of the file (truncated?)",
                c as char
            )),
        }
    }

    fn keyword(&mut self) -> Result<String, ParseError> {
        self.skip()?;
        let s = self.i;
        if self.i < self.b.len() && self.b[self.i] == b'!' {
            self.i += 1; // user-defined keyword
        }
        while self.i < self.b.len()
            && (self.b[self.i].is_ascii_alphanumeric()
                || self.b[self.i] == b'_'
                || self.b[self.i] == b'-')
        {
            self.i += 1;
        }
        if self.i == s {
            return self.err("expected a keyword");
        }
        Ok(String::from_utf8_lossy(&self.b[s..self.i]).to_ascii_uppercase())
    }

    fn string(&mut self) -> Result<String, ParseError> {
        // At the opening quote.
        let start_line = self.line;
        self.i += 1;
        let mut raw: Vec<u8> = Vec::new();
        loop {
            let Some(&c) = self.b.get(self.i) else {
                return Err(ParseError {
                    line: start_line,
                    message: "string is never closed (truncated file?)".into(),
                });
            };
            self.i += 1;
            match c {
                b'\'' => {
                    if self.b.get(self.i) == Some(&b'\'') {
                        raw.push(b'\'');
                        self.i += 1;
                    } else {
                        break;
                    }
                }
                b'\n' => {
                    self.line += 1;
                }
                b'\r' => {}
                _ => raw.push(c),
            }
        }
        Ok(decode_string(&raw))
    }

    fn number(&mut self) -> Result<Param, ParseError> {
        let s = self.i;
        let mut real = false;
        if matches!(self.b.get(self.i), Some(b'+') | Some(b'-')) {
            self.i += 1;
        }
        while let Some(&c) = self.b.get(self.i) {
            match c {
                b'0'..=b'9' => {}
                b'.' => real = true,
                b'E' | b'e' => {
                    real = true;
                    if matches!(self.b.get(self.i + 1), Some(b'+') | Some(b'-')) {
                        self.i += 1;
                    }
                }
                _ => break,
            }
            self.i += 1;
        }
        let text = std::str::from_utf8(&self.b[s..self.i]).unwrap_or("");
        if real {
            // "1." and "1.E5" are legal Part 21 reals.
            let fixed = text.replace(".E", ".0E").replace(".e", ".0e");
            let fixed = if fixed.ends_with('.') {
                format!("{fixed}0")
            } else {
                fixed
            };
            match fixed.parse::<f64>() {
                Ok(x) => Ok(Param::Real(x)),
                Err(_) => self.err(format!("bad real number '{text}'")),
            }
        } else {
            match text.parse::<i64>() {
                Ok(x) => Ok(Param::Int(x)),
                Err(_) => match text.parse::<f64>() {
                    Ok(x) => Ok(Param::Real(x)),
                    Err(_) => self.err(format!("bad number '{text}'")),
                },
            }
        }
    }

    fn reference(&mut self) -> Result<u64, ParseError> {
        self.i += 1; // '#'
        let s = self.i;
        while self.i < self.b.len() && self.b[self.i].is_ascii_digit() {
            self.i += 1;
        }
        std::str::from_utf8(&self.b[s..self.i])
            .ok()
            .and_then(|t| t.parse().ok())
            .map_or_else(|| self.err("bad entity reference"), Ok)
    }

    fn param(&mut self, depth: u32) -> Result<Param, ParseError> {
        if depth > 64 {
            return self.err("parameters nested too deeply");
        }
        match self.peek()? {
            None => self.err("unexpected end of file inside parameters (truncated?)"),
            Some(b'$') => {
                self.i += 1;
                Ok(Param::Null)
            }
            Some(b'*') => {
                self.i += 1;
                Ok(Param::Derived)
            }
            Some(b'\'') => Ok(Param::Str(self.string()?)),
            Some(b'#') => Ok(Param::Ref(self.reference()?)),
            Some(b'"') => {
                self.i += 1;
                let s = self.i;
                while self.i < self.b.len() && self.b[self.i] != b'"' {
                    self.i += 1;
                }
                if self.i >= self.b.len() {
                    return self.err("binary is never closed");
                }
                let v = String::from_utf8_lossy(&self.b[s..self.i]).into_owned();
                self.i += 1;
                Ok(Param::Binary(v))
            }
            Some(b'.') => {
                self.i += 1;
                let s = self.i;
                while self.i < self.b.len()
                    && (self.b[self.i].is_ascii_alphanumeric() || self.b[self.i] == b'_')
                {
                    self.i += 1;
                }
                if self.b.get(self.i) != Some(&b'.') {
                    return self.err("enumeration is not closed by '.'");
                }
                let v = String::from_utf8_lossy(&self.b[s..self.i]).to_ascii_uppercase();
                self.i += 1;
                Ok(Param::Enum(v))
            }
            Some(b'(') => Ok(Param::List(self.list(depth + 1)?)),
            Some(c) if c == b'-' || c == b'+' || c.is_ascii_digit() => self.number(),
            Some(c) if c.is_ascii_alphabetic() || c == b'!' => {
                let name = self.keyword()?;
                let args = self.list(depth + 1)?;
                Ok(Param::Typed(name, args))
            }
            Some(c) => self.err(format!("unexpected '{}' in parameters", c as char)),
        }
    }

    fn list(&mut self, depth: u32) -> Result<Vec<Param>, ParseError> {
        self.expect(b'(')?;
        let mut out = Vec::new();
        if self.peek()? == Some(b')') {
            self.i += 1;
            return Ok(out);
        }
        loop {
            out.push(self.param(depth)?);
            match self.peek()? {
                Some(b',') => self.i += 1,
                Some(b')') => {
                    self.i += 1;
                    return Ok(out);
                }
                Some(c) => return self.err(format!("expected ',' or ')', found '{}'", c as char)),
                None => return self.err("unexpected end of file inside a list (truncated?)"),
            }
        }
    }
}

/// Decodes Part 21 string escapes into UTF-8.
fn decode_string(raw: &[u8]) -> String {
    let mut out = String::with_capacity(raw.len());
    let mut i = 0;
    let hex = |s: &[u8]| u32::from_str_radix(std::str::from_utf8(s).unwrap_or("zz"), 16).ok();
    while i < raw.len() {
        let rest = &raw[i..];
        if rest.starts_with(b"\\\\") {
            out.push('\\');
            i += 2;
        } else if rest.starts_with(b"\\X2\\") || rest.starts_with(b"\\X4\\") {
            let width = if rest[2] == b'2' { 4 } else { 8 };
            i += 4;
            let mut units: Vec<u32> = Vec::new();
            while i + width <= raw.len() && !raw[i..].starts_with(b"\\X0\\") {
                match hex(&raw[i..i + width]) {
                    Some(u) => units.push(u),
                    None => break,
                }
                i += width;
            }
            if raw[i..].starts_with(b"\\X0\\") {
                i += 4;
            }
            if width == 4 {
                let u16s: Vec<u16> = units.iter().map(|&u| u as u16).collect();
                out.push_str(&String::from_utf16_lossy(&u16s));
            } else {
                out.extend(units.iter().filter_map(|&u| char::from_u32(u)));
            }
        } else if rest.starts_with(b"\\X\\") && rest.len() >= 5 {
            if let Some(c) = hex(&rest[3..5]).and_then(char::from_u32) {
                out.push(c);
            }
            i += 5;
        } else if rest.starts_with(b"\\S\\") && rest.len() >= 4 {
            if let Some(c) = char::from_u32(rest[3] as u32 + 128) {
                out.push(c);
            }
            i += 4;
        } else if rest.starts_with(b"\\P") && rest.len() >= 4 && rest[3] == b'\\' {
            i += 4; // code page switch: ignored
        } else {
            // Plain bytes; accept UTF-8 written directly by lax writers.
            let end = raw[i..]
                .iter()
                .position(|&c| c == b'\\')
                .map_or(raw.len(), |p| i + p.max(1));
            out.push_str(&String::from_utf8_lossy(&raw[i..end]));
            i = end;
        }
    }
    out
}

/// Parses a whole exchange structure.
pub fn parse(bytes: &[u8]) -> Result<StepFile, ParseError> {
    let mut c = Cursor {
        b: bytes,
        i: 0,
        line: 1,
    };
    if bytes.starts_with(&[0xEF, 0xBB, 0xBF]) {
        c.i = 3;
    }
    if c.peek()?.is_none() {
        return c.err("the file is empty");
    }
    let magic = c.keyword().map_err(|_| ParseError {
        line: c.line,
        message: "not a STEP file (no ISO-10303-21 header)".into(),
    })?;
    if magic != "ISO-10303-21" {
        return c.err(format!(
            "not a STEP file (starts with '{magic}', expected ISO-10303-21)"
        ));
    }
    c.expect(b';')?;
    let mut file = StepFile::default();
    let kw = c.keyword()?;
    if kw != "HEADER" {
        return c.err("expected HEADER");
    }
    c.expect(b';')?;
    loop {
        let kw = c.keyword()?;
        if kw == "ENDSEC" {
            c.expect(b';')?;
            break;
        }
        let args = c.list(1)?;
        c.expect(b';')?;
        file.header.push((kw, args));
    }
    loop {
        let kw = match c.keyword() {
            Ok(k) => k,
            Err(_) if c.peek()?.is_none() => {
                return c.err("the file ends without END-ISO-10303-21 (truncated?)");
            }
            Err(e) => return Err(e),
        };
        match kw.as_str() {
            "END-ISO-10303-21" => break,
            "DATA" => {
                if c.peek()? == Some(b'(') {
                    c.list(1)?;
                }
                c.expect(b';')?;
                data_section(&mut c, &mut file)?;
            }
            _ => {
                // Other sections (ANCHOR, REFERENCE, SIGNATURE): skip their entries.
                while c.peek()?.is_some() {
                    if c.keyword().ok().as_deref() == Some("ENDSEC") {
                        c.expect(b';')?;
                        break;
                    }
                    c.i = (c.i + 1).min(c.b.len());
                }
            }
        }
    }
    file.index.reserve(file.entities.len());
    for (i, e) in file.entities.iter().enumerate() {
        if file.index.insert(e.id, i).is_some() {
            return Err(ParseError {
                line: e.line,
                message: format!("entity #{} is defined twice", e.id),
            });
        }
    }
    Ok(file)
}

fn data_section(c: &mut Cursor, file: &mut StepFile) -> Result<(), ParseError> {
    loop {
        match c.peek()? {
            None => return c.err("the DATA section ends without ENDSEC (truncated?)"),
            Some(b'#') => {
                let line = c.line;
                let id = c.reference()?;
                c.expect(b'=')?;
                let mut parts = Vec::new();
                if c.peek()? == Some(b'(') {
                    c.i += 1;
                    loop {
                        if c.peek()? == Some(b')') {
                            c.i += 1;
                            break;
                        }
                        let name = c.keyword()?;
                        let args = c.list(1)?;
                        parts.push((name, args));
                    }
                    if parts.is_empty() {
                        return c.err(format!("entity #{id} is an empty complex instance"));
                    }
                } else {
                    let name = c.keyword()?;
                    let args = c.list(1)?;
                    parts.push((name, args));
                }
                c.expect(b';')?;
                file.entities.push(RawEntity { id, parts, line });
            }
            Some(_) => {
                let kw = c.keyword()?;
                if kw == "ENDSEC" {
                    c.expect(b';')?;
                    return Ok(());
                }
                return c.err(format!(
                    "expected an entity instance or ENDSEC, found '{kw}'"
                ));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wrap(data: &str) -> String {
        format!(
            "ISO-10303-21;\nHEADER;\nFILE_SCHEMA(('AUTOMOTIVE_DESIGN'));\nENDSEC;\nDATA;\n{data}\nENDSEC;\nEND-ISO-10303-21;\n"
        )
    }

    /// Complex instances, comments between tokens, typed values, `$` and `*`.
    #[test]
    fn parses_complex_instances_comments_and_typed_values() {
        let f = parse(
            wrap(
                "#1 = ( LENGTH_UNIT() NAMED_UNIT(*) /* c */ SI_UNIT(.MILLI.,.METRE.) );\n\
             #2=UNCERTAINTY_MEASURE_WITH_UNIT(LENGTH_MEASURE(1.E-07),#1,'d',$);\n\
             #3 = CARTESIAN_POINT ( '' , ( 1. , -2.5E+01 , 3 ) ) ;",
            )
            .as_bytes(),
        )
        .unwrap();
        let u = f.get(1).unwrap();
        assert_eq!(u.parts.len(), 3);
        assert_eq!(u.part("SI_UNIT").unwrap()[0], Param::Enum("MILLI".into()));
        assert_eq!(u.part("NAMED_UNIT").unwrap()[0], Param::Derived);
        let m = f.get(2).unwrap();
        assert_eq!(m.parts[0].1[0].as_f64(), Some(1e-7));
        assert_eq!(m.parts[0].1[3], Param::Null);
        let p = f.get(3).unwrap().parts[0].1[1]
            .as_list()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect::<Vec<_>>();
        assert_eq!(p, vec![1.0, -25.0, 3.0]);
    }

    /// Encoded strings: a Cyrillic name in \X2\ (as SolidWorks writes), an apostrophe, a line
    /// break inside the string, \X\ and \S\.
    #[test]
    fn decodes_string_encodings() {
        let f = parse(
            wrap("#1=PRODUCT('\\X2\\04140435\\X0\\ta''l\nx','\\X\\E9\\S\\i',$,());").as_bytes(),
        )
        .unwrap();
        let p = &f.get(1).unwrap().parts[0].1;
        assert_eq!(p[0].as_str(), Some("Деta'lx"));
        assert_eq!(p[1].as_str(), Some("éé"));
    }

    #[test]
    fn truncated_and_garbage_files_give_line_numbered_errors() {
        let full = wrap("#1=CARTESIAN_POINT('',(1.,2.,3.));\n#2=DIRECTION('',(0.,0.,1.));");
        let cut = &full[..full.find("#2=DIR").unwrap() + 10];
        let e = parse(cut.as_bytes()).unwrap_err();
        assert!(
            e.message.contains("truncated") || e.message.contains("end of file"),
            "{e}"
        );
        assert!(
            parse(b"\x00\x01garbage")
                .unwrap_err()
                .message
                .contains("not a STEP file")
        );
        assert!(parse(b"").unwrap_err().message.contains("empty"));
        let e = parse(wrap("#1=A(1);\n#1=B(2);").as_bytes()).unwrap_err();
        assert!(e.message.contains("twice"));
    }

    #[test]
    fn lower_case_keywords_are_accepted() {
        let f = parse(wrap("#5 = cartesian_point( '', ( 0.0, 1.0 ) );").as_bytes()).unwrap();
        assert_eq!(f.get(5).unwrap().parts[0].0, "CARTESIAN_POINT");
    }
}
