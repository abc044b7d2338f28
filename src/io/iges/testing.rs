//! A minimal IGES writer for the reader's tests: entities in, an 80-column file out.

/// One entity to write.
#[derive(Debug, Clone)]
pub struct Spec {
    /// Entity type.
    pub kind: u32,
    /// Form number.
    pub form: i32,
    /// Free-format parameters after the type, comma-separated.
    pub params: String,
    /// Transformation matrix pointer (0: none).
    pub transform: i64,
    /// Status number, eight digits.
    pub status: &'static str,
    /// Colour number (negative: a 314's pointer).
    pub color: i64,
}

/// Entities in directory order; each `add` returns the entity's pointer (its DE number).
#[derive(Debug, Default)]
pub struct Writer {
    specs: Vec<Spec>,
}

impl Writer {
    /// Adds an independent entity.
    pub fn add(&mut self, kind: u32, form: i32, params: &str) -> i64 {
        self.add_spec(Spec {
            kind,
            form,
            params: params.to_string(),
            transform: 0,
            status: "00000000",
            color: 0,
        })
    }

    /// Adds an entity that belongs to another (status: physically dependent).
    pub fn add_sub(&mut self, kind: u32, form: i32, params: &str) -> i64 {
        self.add_spec(Spec {
            kind,
            form,
            params: params.to_string(),
            transform: 0,
            status: "00010000",
            color: 0,
        })
    }

    /// Adds an entity as specified.
    pub fn add_spec(&mut self, s: Spec) -> i64 {
        self.specs.push(s);
        2 * self.specs.len() as i64 - 1
    }

    /// The entity at pointer `de`, to change.
    pub fn spec(&mut self, de: i64) -> &mut Spec {
        &mut self.specs[(de as usize - 1) / 2]
    }

    /// The file, in millimetres with the given resolution.
    pub fn bytes(&self, resolution: f64) -> Vec<u8> {
        let rec = |text: &str, letter: char, n: usize| format!("{text:<72}{letter}{n:>7}\n");
        let mut out = rec("bubblemesh test file", 'S', 1);
        let global = format!(
            "1H,,1H;,4Htest,8Htest.igs,10Hbubblemesh,4Htest,32,38,6,308,15,4Htest,1.,2,2HMM,1,\
             1.,15H20261225.000000,{resolution:e},1000.,4Htest,4Htest,11,0,15H20261225.000000;"
        );
        let gl: Vec<String> = chunks(&global, 72);
        for (i, g) in gl.iter().enumerate() {
            out += &rec(g, 'G', i + 1);
        }
        let mut dir = String::new();
        let mut par = String::new();
        let mut pline = 1;
        for (i, s) in self.specs.iter().enumerate() {
            let de = 2 * i + 1;
            let text = format!("{},{};", s.kind, s.params);
            let lines = chunks(&text, 64);
            dir += &rec(
                &format!(
                    "{:>8}{:>8}{:>8}{:>8}{:>8}{:>8}{:>8}{:>8}{:>8}",
                    s.kind, pline, 0, 0, 0, 0, s.transform, 0, s.status
                ),
                'D',
                de,
            );
            dir += &rec(
                &format!(
                    "{:>8}{:>8}{:>8}{:>8}{:>8}{:>8}{:>8}{:>8}{:>8}",
                    s.kind,
                    0,
                    s.color,
                    lines.len(),
                    s.form,
                    "",
                    "",
                    "",
                    0
                ),
                'D',
                de + 1,
            );
            for l in &lines {
                par += &rec(&format!("{l:<64}{de:>8}"), 'P', pline);
                pline += 1;
            }
        }
        out += &dir;
        out += &par;
        out += &rec(
            &format!(
                "S{:>7}G{:>7}D{:>7}P{:>7}",
                1,
                gl.len(),
                2 * self.specs.len(),
                pline - 1
            ),
            'T',
            1,
        );
        out.into_bytes()
    }
}

/// `text` cut into pieces of at most `n` characters, after a comma where one is near.
fn chunks(text: &str, n: usize) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while rest.len() > n {
        let cut = rest[..n].rfind(',').map_or(n, |i| i + 1);
        out.push(rest[..cut].to_string());
        rest = &rest[cut..];
    }
    out.push(rest.to_string());
    out
}
