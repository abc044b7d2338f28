//! The physical layer of an IGES 5.3 file (issue 35's reader, its first stage): fixed
//! 80-column records in the Start, Global, Directory Entry, Parameter Data and Terminate
//! sections (IGES 5.3, ANSI/US PRO/IPO-100-1996, chapter 2), decoded into entities with their
//! directory fields and free-format parameters. What the entities mean (curves, surfaces,
//! trimming, B-rep) is the next stage's.
//!
//! Contract: [`parse`] reads the whole file or says why not, naming the line (1-based, in the
//! file) and, past the directory, the entity (its directory sequence number and type): lines
//! under 73 columns, a section letter out of S, G, D, P, T order or unknown (the compressed
//! form's C included), sequence numbers that skip, a directory entry without its second line,
//! a parameter pointer outside the Parameter section or whose lines point back at another
//! entry, parameters cut short (no record delimiter), a Hollerith string longer than what
//! follows, a number that does not parse, a Terminate count that disagrees. Never panics.
//! The Global section's delimiters are honoured in the Parameter section; its units become a
//! scale to millimetres and its resolution the file's tolerance.

use std::fmt;

/// A free-format parameter.
#[derive(Debug, Clone, PartialEq)]
pub enum Param {
    /// An integer (also pointers: a directory sequence number, negated for some uses).
    Int(i64),
    /// A real (E or D exponents).
    Real(f64),
    /// A Hollerith string.
    Str(String),
    /// An empty field: the entity's default.
    Default,
}

impl Param {
    /// The parameter as a real (an integer converts); None for a string.
    pub fn real(&self) -> Option<f64> {
        match self {
            Param::Int(i) => Some(*i as f64),
            Param::Real(r) => Some(*r),
            _ => None,
        }
    }
    /// The parameter as an integer; None for a real or a string.
    pub fn int(&self) -> Option<i64> {
        match self {
            Param::Int(i) => Some(*i),
            _ => None,
        }
    }
}

/// The Global section's fields this reader uses (IGES 5.3, table 3).
#[derive(Debug, Clone, PartialEq)]
pub struct Global {
    /// Parameter delimiter (field 1, default ',').
    pub param_delimiter: char,
    /// Record delimiter (field 2, default ';').
    pub record_delimiter: char,
    /// Product identification from the sender (field 3).
    pub product: String,
    /// File name (field 4).
    pub file_name: String,
    /// Native system identification (field 5).
    pub system: String,
    /// Preprocessor version (field 6).
    pub preprocessor: String,
    /// Model space scale (field 13, default 1).
    pub model_scale: f64,
    /// Units flag (field 14: 1 inch, 2 mm, 3 named by field 15, 4 ft, 5 mile, 6 m, 7 km,
    /// 8 mil, 9 micron, 10 cm, 11 microinch).
    pub unit_flag: i64,
    /// Units name (field 15).
    pub unit_name: String,
    /// Minimum user-intended resolution, in model units (field 19): the file's tolerance.
    pub resolution: f64,
    /// Approximate maximum coordinate, in model units (field 20; 0 when not given).
    pub max_coordinate: f64,
}

impl Global {
    /// Millimetres per model unit; None for a unit this reader does not know.
    pub fn millimetres_per_unit(&self) -> Option<f64> {
        let by_name = |name: &str| match name.trim().to_ascii_uppercase().as_str() {
            "IN" | "INCH" => Some(25.4),
            "MM" => Some(1.0),
            "FT" => Some(304.8),
            "MI" => Some(1_609_344.0),
            "M" => Some(1000.0),
            "KM" => Some(1_000_000.0),
            "MIL" => Some(0.0254),
            "UM" | "MICRON" => Some(0.001),
            "CM" => Some(10.0),
            "UIN" => Some(0.0000254),
            _ => None,
        };
        match self.unit_flag {
            1 => Some(25.4),
            2 => Some(1.0),
            3 => by_name(&self.unit_name),
            4 => Some(304.8),
            5 => Some(1_609_344.0),
            6 => Some(1000.0),
            7 => Some(1_000_000.0),
            8 => Some(0.0254),
            9 => Some(0.001),
            10 => Some(10.0),
            11 => Some(0.0000254),
            _ => None,
        }
    }
}

/// The Status Number of a directory entry (field 9: four two-digit parts).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Status {
    /// 0 visible, 1 blanked.
    pub blank: u8,
    /// 0 independent, 1 physically dependent, 2 logically dependent, 3 both.
    pub subordinate: u8,
    /// 0 geometry, 1 annotation, 2 definition, 3 other, 4 logical/positional, 5 2D
    /// parametric, 6 construction geometry.
    pub use_flag: u8,
    /// 0 global top down, 1 global defer, 2 use the hierarchy property.
    pub hierarchy: u8,
}

/// One entity: its directory entry and its parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Entity {
    /// Its directory sequence number (the first of its two lines; pointers name it).
    pub de: u32,
    /// Entity type number (field 1).
    pub kind: u32,
    /// Form number (field 15).
    pub form: i32,
    /// Pointer to its transformation matrix (entity 124), 0 for none (field 7).
    pub transform: u32,
    /// Level number, or a negated pointer to a property (field 5).
    pub level: i64,
    /// Colour number (1-8), or a negated pointer to a colour entity 314 (field 13).
    pub color: i64,
    /// Status number (field 9).
    pub status: Status,
    /// Entity label (field 18).
    pub label: String,
    /// Entity subscript number (field 19).
    pub subscript: i64,
    /// Parameters after the entity type.
    pub params: Vec<Param>,
}

/// A whole file.
#[derive(Debug, Clone, PartialEq)]
pub struct IgesFile {
    /// The Start section's text, its lines joined by newlines.
    pub start: String,
    /// The Global section.
    pub global: Global,
    /// The entities in directory order.
    pub entities: Vec<Entity>,
}

impl IgesFile {
    /// The entity a pointer (directory sequence number) names.
    pub fn entity(&self, de: i64) -> Option<&Entity> {
        let de = u32::try_from(de).ok()?;
        if de.is_multiple_of(2) {
            return None;
        }
        self.entities.get((de / 2) as usize).filter(|e| e.de == de)
    }
}

/// Why a file could not be read: where, and what.
#[derive(Debug, Clone, PartialEq)]
pub struct IgesError {
    /// The line (1-based, in the file).
    pub line: usize,
    /// The entity concerned (directory sequence number, type), past the directory.
    pub entity: Option<(u32, u32)>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for IgesError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}", self.line)?;
        if let Some((de, kind)) = self.entity {
            write!(f, ", entity #{de} (type {kind})")?;
        }
        write!(f, ": {}", self.message)
    }
}

/// One record: its text (columns 1-72), section letter and sequence number.
struct Record<'a> {
    line: usize,
    text: &'a str,
    sequence: u32,
}

/// Reads the file (module contract).
pub fn parse(bytes: &[u8]) -> Result<IgesFile, IgesError> {
    let text = String::from_utf8_lossy(bytes);
    let at = |line: usize, message: String| IgesError {
        line,
        entity: None,
        message,
    };
    let mut sections: [Vec<Record>; 5] = Default::default();
    let order = ['S', 'G', 'D', 'P', 'T'];
    let mut current = 0;
    for (n, raw) in text.split('\n').enumerate() {
        let line = raw.strip_suffix('\r').unwrap_or(raw);
        if line.trim().is_empty() {
            continue;
        }
        if !line.is_char_boundary(72) || line.len() < 73 {
            return Err(at(
                n + 1,
                format!("a record of {} columns (80 expected)", line.chars().count()),
            ));
        }
        let letter = line[72..].chars().next().unwrap_or(' ');
        let Some(section) = order.iter().position(|&c| c == letter) else {
            let why = if letter == 'C' {
                "the compressed form of IGES (section C) is not supported".to_string()
            } else {
                format!("section letter {letter:?} in column 73 (S, G, D, P or T expected)")
            };
            return Err(at(n + 1, why));
        };
        if section < current {
            return Err(at(
                n + 1,
                format!("section {letter} after section {}", order[current]),
            ));
        }
        current = section;
        // Columns 74-80, after the letter (whatever its width in bytes).
        let digits = line[72 + letter.len_utf8()..]
            .chars()
            .take(7)
            .collect::<String>();
        let sequence: u32 = digits.trim().parse().map_err(|_| {
            at(
                n + 1,
                format!("sequence number {:?} in columns 74-80", digits.trim()),
            )
        })?;
        let expected = sections[section].len() as u32 + 1;
        if sequence != expected {
            return Err(at(
                n + 1,
                format!("sequence number {sequence} in section {letter} ({expected} expected)"),
            ));
        }
        sections[section].push(Record {
            line: n + 1,
            text: &line[..72],
            sequence,
        });
    }
    let [start, global, directory, parameters, terminate] = sections;
    if directory.is_empty() {
        let line = global.last().or(start.last()).map_or(1, |r| r.line + 1);
        return Err(at(line, "no Directory Entry section".into()));
    }
    let counts = [start.len(), global.len(), directory.len(), parameters.len()];
    let global = parse_global(&global)?;
    let entities = parse_entities(&directory, &parameters, &global)?;
    if let Some(t) = terminate.first() {
        let field = |k: usize| t.text.get(8 * k..8 * k + 8).unwrap_or("");
        for (k, (letter, count)) in ['S', 'G', 'D', 'P'].iter().zip(counts).enumerate() {
            let f = field(k);
            if f.starts_with(*letter)
                && let Ok(said) = f[1..].trim().parse::<usize>()
                && said != count
            {
                return Err(at(
                    t.line,
                    format!(
                        "the Terminate section counts {said} {letter} records, the file has {count}"
                    ),
                ));
            }
        }
    }
    Ok(IgesFile {
        start: start
            .iter()
            .map(|r| r.text.trim_end())
            .collect::<Vec<_>>()
            .join("\n"),
        global,
        entities,
    })
}

/// The Global section: delimiters first (their own defaults), then the fields.
fn parse_global(records: &[Record]) -> Result<Global, IgesError> {
    let text: String = records.iter().map(|r| r.text).collect();
    let line = records.first().map_or(1, |r| r.line);
    let err = |message: String| IgesError {
        line,
        entity: None,
        message: format!("Global section: {message}"),
    };
    // Fields 1 and 2 name the delimiters as 1Hx (or are empty: ',' and ';').
    let delimiter = |rest: &str, default: char| -> Result<(char, usize), IgesError> {
        let skipped = rest.len() - rest.trim_start().len();
        match rest.trim_start().strip_prefix("1H") {
            Some(after) => {
                let c = after
                    .chars()
                    .next()
                    .ok_or_else(|| err("cut short".into()))?;
                Ok((c, skipped + 2 + c.len_utf8()))
            }
            None => Ok((default, skipped)),
        }
    };
    let (param, used) = delimiter(&text, ',')?;
    let rest = text[used..].trim_start();
    let rest = rest
        .strip_prefix(param)
        .ok_or_else(|| err("delimiter field 1 is not 1Hx".into()))?;
    let (record, used) = delimiter(rest, ';')?;
    let rest = rest[used..].trim_start();
    if rest.starts_with(record) {
        return Ok(default_global(param, record));
    }
    let rest = rest
        .strip_prefix(param)
        .ok_or_else(|| err("delimiter field 2 is not 1Hx".into()))?;
    let fields = split_params(rest, param, record).map_err(err)?;
    let s = |k: usize| match fields.get(k.wrapping_sub(3)) {
        Some(Param::Str(s)) => s.clone(),
        _ => String::new(),
    };
    let r = |k: usize, default: f64| {
        fields
            .get(k.wrapping_sub(3))
            .and_then(Param::real)
            .unwrap_or(default)
    };
    let mut g = default_global(param, record);
    g.product = s(3);
    g.file_name = s(4);
    g.system = s(5);
    g.preprocessor = s(6);
    g.model_scale = r(13, 1.0);
    g.unit_flag = r(14, 1.0) as i64;
    g.unit_name = s(15);
    g.resolution = r(19, 0.0);
    g.max_coordinate = r(20, 0.0);
    Ok(g)
}

fn default_global(param_delimiter: char, record_delimiter: char) -> Global {
    Global {
        param_delimiter,
        record_delimiter,
        product: String::new(),
        file_name: String::new(),
        system: String::new(),
        preprocessor: String::new(),
        model_scale: 1.0,
        unit_flag: 1,
        unit_name: String::new(),
        resolution: 0.0,
        max_coordinate: 0.0,
    }
}

/// Free-format parameters up to the record delimiter: integers, reals, Hollerith strings,
/// empty fields. Err when the record delimiter never comes or a field does not parse.
fn split_params(text: &str, param: char, record: char) -> Result<Vec<Param>, String> {
    let mut out = Vec::new();
    let chars: Vec<char> = text.chars().collect();
    let mut i = 0;
    loop {
        while i < chars.len() && chars[i] == ' ' {
            i += 1;
        }
        // A Hollerith string: digits, H, then that many characters.
        let digits_end = (i..chars.len())
            .find(|&k| !chars[k].is_ascii_digit())
            .unwrap_or(chars.len());
        let value = if digits_end > i && digits_end < chars.len() && chars[digits_end] == 'H' {
            let n: usize = chars[i..digits_end]
                .iter()
                .collect::<String>()
                .parse()
                .map_err(|_| "a Hollerith count too large".to_string())?;
            let from = digits_end + 1;
            if from + n > chars.len() {
                return Err(format!(
                    "a Hollerith string of {n} characters with {} left",
                    chars.len() - from
                ));
            }
            i = from + n;
            Param::Str(chars[from..from + n].iter().collect())
        } else {
            let end = (i..chars.len())
                .find(|&k| chars[k] == param || chars[k] == record)
                .ok_or_else(|| format!("no record delimiter {record:?} (cut short?)"))?;
            let field: String = chars[i..end].iter().collect();
            i = end;
            number(field.trim())?
        };
        while i < chars.len() && chars[i] == ' ' {
            i += 1;
        }
        out.push(value);
        match chars.get(i) {
            Some(&c) if c == param => i += 1,
            Some(&c) if c == record => return Ok(out),
            Some(c) => return Err(format!("{c:?} after a field (a delimiter expected)")),
            None => return Err(format!("no record delimiter {record:?} (cut short?)")),
        }
    }
}

/// An integer, a real (E or D exponent, digits on either side of the point) or empty.
fn number(field: &str) -> Result<Param, String> {
    if field.is_empty() {
        return Ok(Param::Default);
    }
    if let Ok(i) = field.parse::<i64>() {
        return Ok(Param::Int(i));
    }
    let normal = field.replace(['D', 'd'], "E");
    let normal = normal.strip_prefix('+').unwrap_or(&normal);
    match normal.parse::<f64>() {
        Ok(r) if r.is_finite() && !normal.contains(['i', 'I', 'n', 'N']) => Ok(Param::Real(r)),
        _ => Err(format!("{field:?} is not a number")),
    }
}

/// The directory's entries with their parameters.
fn parse_entities(
    directory: &[Record],
    parameters: &[Record],
    global: &Global,
) -> Result<Vec<Entity>, IgesError> {
    if !directory.len().is_multiple_of(2) {
        let last = directory.last().map_or(1, |r| r.line);
        return Err(IgesError {
            line: last,
            entity: None,
            message: "a directory entry without its second line".into(),
        });
    }
    let mut out = Vec::with_capacity(directory.len() / 2);
    for pair in directory.chunks(2) {
        let (a, b) = (&pair[0], &pair[1]);
        let int = |r: &Record, k: usize| -> Result<i64, IgesError> {
            let f = field(r, k);
            if f.is_empty() {
                return Ok(0);
            }
            f.parse().map_err(|_| IgesError {
                line: r.line,
                entity: None,
                message: format!("directory field {} is {f:?}, not an integer", k + 1),
            })
        };
        let kind = int(a, 0)?;
        let de = a.sequence;
        let entity = Some((de, kind.max(0) as u32));
        let err = |line: usize, message: String| IgesError {
            line,
            entity,
            message,
        };
        if int(b, 0)? != kind {
            return Err(err(
                b.line,
                "the entry's two lines name different types".into(),
            ));
        }
        let pointer = int(a, 1)?;
        let count = int(b, 3)?;
        let status = field(a, 8);
        let status = format!("{status:0>8}");
        let status = Status {
            blank: status[0..2].trim().parse().unwrap_or(0),
            subordinate: status[2..4].trim().parse().unwrap_or(0),
            use_flag: status[4..6].trim().parse().unwrap_or(0),
            hierarchy: status[6..8].trim().parse().unwrap_or(0),
        };
        let params = entity_params(parameters, pointer, count, de, global)
            .map_err(|(line, m)| err(line.unwrap_or(a.line), m))?;
        // The first parameter is the entity type again.
        let (first, params) = params
            .split_first()
            .ok_or_else(|| err(a.line, "no parameters".into()))?;
        if first.int() != Some(kind) {
            return Err(err(
                a.line,
                format!("its parameters begin with {first:?}, not its type"),
            ));
        }
        out.push(Entity {
            de,
            kind: kind.max(0) as u32,
            form: int(b, 4)? as i32,
            transform: int(a, 6)?.max(0) as u32,
            level: int(a, 4)?,
            color: int(b, 2)?,
            status,
            label: field(b, 7).to_string(),
            subscript: int(b, 8)?,
            params: params.to_vec(),
        });
    }
    Ok(out)
}

/// Directory field k (0-based) of a record: eight columns, trimmed.
fn field<'a>(r: &Record<'a>, k: usize) -> &'a str {
    r.text.get(8 * k..8 * k + 8).unwrap_or("").trim()
}

/// The parameters of the entry at directory line `de`: `count` Parameter lines from line
/// `pointer`, each pointing back at `de` (columns 66-72), their columns 1-64 joined.
fn entity_params(
    parameters: &[Record],
    pointer: i64,
    count: i64,
    de: u32,
    global: &Global,
) -> Result<Vec<Param>, (Option<usize>, String)> {
    let first = usize::try_from(pointer).ok().filter(|&p| p >= 1);
    let n = usize::try_from(count).ok().filter(|&n| n >= 1);
    let (Some(first), Some(n)) = (first, n) else {
        return Err((None, format!("parameter pointer {pointer}, {count} lines")));
    };
    if first - 1 + n > parameters.len() {
        return Err((
            None,
            format!(
                "parameter lines {first}-{} beyond the Parameter section's {}",
                first - 1 + n,
                parameters.len()
            ),
        ));
    }
    let mut text = String::new();
    for r in &parameters[first - 1..first - 1 + n] {
        let back = r.text.get(64..72).unwrap_or("").trim();
        if back.parse::<u32>().ok() != Some(de) {
            return Err((
                Some(r.line),
                format!(
                    "Parameter line {} points at directory entry {back:?}",
                    r.sequence
                ),
            ));
        }
        text.push_str(r.text.get(..64).unwrap_or(r.text));
    }
    let line = parameters[first - 1].line;
    split_params(&text, global.param_delimiter, global.record_delimiter)
        .map_err(|m| (Some(line), format!("parameters: {m}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An 80-column record: text (up to 72 columns), section letter, sequence number.
    fn record(text: &str, letter: char, n: u32) -> String {
        format!("{text:<72}{letter}{n:>7}\n")
    }

    /// A directory entry's two lines for entity `kind` with parameters from line `p`.
    fn entry(kind: u32, p: u32, lines: u32, de: u32, form: u32) -> String {
        record(
            &format!(
                "{kind:>8}{p:>8}{:>8}{:>8}{:>8}{:>8}{:>8}{:>8}{:>8}",
                0, 0, 0, 0, 0, 0, "00000000"
            ),
            'D',
            de,
        ) + &record(
            &format!(
                "{kind:>8}{:>8}{:>8}{lines:>8}{form:>8}{:>8}{:>8}{:>8}{:>8}",
                0, 3, "", "", "POINT", 1
            ),
            'D',
            de + 1,
        )
    }

    fn param(text: &str, de: u32, n: u32) -> String {
        record(&format!("{text:<64}{de:>8}"), 'P', n)
    }

    /// A small file: one point (116) whose parameters span two lines, and a line (110).
    fn small() -> String {
        let mut f = record("a test file", 'S', 1);
        f += &record(
            "1H,,1H;,4Htest,8Htest.igs,6Hsystem,3H1.0,32,38,6,308,15,4Htest,1.,",
            'G',
            1,
        );
        f += &record("2,2HMM,1,1.,15H20261225.120000,0.001,100.,,,11,0,;", 'G', 2);
        f += &entry(116, 1, 2, 1, 0);
        f += &entry(110, 3, 1, 3, 0);
        f += &param("116,1.5,", 1, 1);
        f += &param("-2.D0,3E1;", 1, 2);
        f += &param("110,0.,0.,0.,1.,2.,3.;", 3, 3);
        f += &record("S      1G      2D      4P      3", 'T', 1);
        f
    }

    /// Fields, units and parameters read as the writer put them: a Hollerith string, D and E
    /// exponents, a parameter record across two lines.
    #[test]
    fn reads_the_sections_of_a_small_file() {
        let f = parse(small().as_bytes()).unwrap();
        assert_eq!(f.start, "a test file");
        assert_eq!(
            (f.global.system.as_str(), f.global.unit_flag),
            ("system", 2)
        );
        assert_eq!(f.global.millimetres_per_unit(), Some(1.0));
        assert_eq!(
            (f.global.resolution, f.global.max_coordinate),
            (0.001, 100.0)
        );
        assert_eq!(f.entities.len(), 2);
        let point = &f.entities[0];
        assert_eq!(
            (point.de, point.kind, point.color, point.label.as_str()),
            (1, 116, 3, "POINT")
        );
        assert_eq!(
            point.params,
            vec![Param::Real(1.5), Param::Real(-2.0), Param::Real(30.0)]
        );
        assert_eq!(f.entity(3).map(|e| e.kind), Some(110));
        assert_eq!(f.entity(2), None, "pointers name an entry's first line");
    }

    /// The sequence number is all of columns 74-80: a number that starts in column 74 (as a
    /// seven-digit one must) is read whole.
    #[test]
    fn sequence_numbers_fill_columns_74_to_80() {
        let text = small().replacen(
            &record("a test file", 'S', 1),
            &format!("{:<72}S{:<7}\n", "a test file", 1),
            1,
        );
        assert!(text.starts_with(&format!("{:<72}S1 ", "a test file")));
        assert_eq!(parse(text.as_bytes()).unwrap().start, "a test file");
    }

    /// Each kind of damage is an error naming its line (and, past the directory, the
    /// entity), never a panic.
    #[test]
    fn damage_is_named_by_line_and_entity() {
        let good = small();
        let lines: Vec<&str> = good.lines().collect();
        let join = |ls: &[String]| ls.iter().map(|l| format!("{l}\n")).collect::<String>();
        let with = |k: usize, replaced: &str| {
            let mut ls: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
            ls[k] = replaced.to_string();
            join(&ls)
        };
        let cases: Vec<(String, usize, &str)> = vec![
            (with(3, &lines[3][..40]), 4, "columns"),
            (
                with(
                    3,
                    &lines[3]
                        .replacen('D', "X", 1)
                        .replace("       1D", "       1X"),
                ),
                4,
                "section letter",
            ),
            (
                with(3, &lines[3].replace("D      1", "D      7")),
                4,
                "sequence number",
            ),
            (
                with(7, &param("116,1.5,", 5, 1)),
                8,
                "points at directory entry",
            ),
            (with(8, &param("-2.D0,3E1,", 1, 2)), 8, "record delimiter"),
            (
                with(9, &param("110,0.,0.,zero,1.,2.,3.;", 3, 3)),
                10,
                "not a number",
            ),
            (with(9, &param("110,0.,0.,99Habc;", 3, 3)), 10, "Hollerith"),
            (
                with(3, &lines[3].replace("       1       0", "       9       0")),
                4,
                "beyond",
            ),
            (
                lines[..6].iter().map(|l| format!("{l}\n")).collect(),
                6,
                "second line",
            ),
        ];
        for (text, line, what) in cases {
            let e = parse(text.as_bytes()).expect_err(what);
            assert_eq!(e.line, line, "{what}: {e}");
            assert!(e.to_string().contains(what), "{what}: {e}");
        }
        let e = parse(
            good.replace(
                "S      1G      2D      4P      3",
                "S      1G      2D      6P      3",
            )
            .as_bytes(),
        )
        .unwrap_err();
        assert!(e.to_string().contains("Terminate"), "{e}");
        let wide = format!("{:<72}\u{e9}{:>7}\n", "", 1);
        let e = parse(wide.as_bytes()).unwrap_err();
        assert!(e.to_string().contains("section letter"), "{e}");
        assert!(parse(b"\xff\xfe garbage").is_err());
        assert!(parse(b"").is_err());
    }

    /// Every file of the shared IGES corpus reads, its units known, with surface entities
    /// (108-128 and 140 surfaces, 143 bounded and 144 trimmed ones, 510 B-rep faces).
    #[test]
    fn reads_every_file_of_the_iges_corpus() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/iges-corpus");
        let Ok(listing) = std::fs::read_dir(&dir) else {
            eprintln!("skipped: {} not found", dir.display());
            return;
        };
        let mut files: Vec<_> = listing
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "igs" || x == "iges"))
            .collect();
        files.sort();
        assert!(files.len() >= 13, "{} IGES files", files.len());
        for path in files {
            let bytes = std::fs::read(&path).unwrap();
            let f = parse(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let name = path.file_name().unwrap().to_string_lossy();
            assert!(
                f.global.millimetres_per_unit().is_some(),
                "{name}: units {:?}",
                f.global
            );
            assert!(!f.entities.is_empty(), "{name}");
            let faces = f
                .entities
                .iter()
                .filter(|e| {
                    matches!(
                        e.kind,
                        108 | 114 | 118 | 120 | 122 | 128 | 140 | 143 | 144 | 510
                    )
                })
                .count();
            assert!(faces > 0, "{name}: no surface entities");
        }
    }
}
