//! Bad input never panics the readers: every fixture, truncated at many points and with bytes
//! flipped, inserted and deleted (a fixed pseudo-random sequence, so a failure names a
//! reproducible case), either reads or fails with an error; the same for patch JSON. Not a
//! replacement for coverage-guided fuzzing, but it runs on every `cargo test`. Set
//! BUBBLEMESH_DUMP_FAILURES=DIR to write the failing inputs there, BUBBLEMESH_MUTATION_CASES=N
//! for a longer run.

mod common;

use common::fixture;

/// xorshift64*: deterministic, no dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545F4914F6CDD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Characters that matter to Part 21 and JSON: mutations built from them reach deeper.
const TOKENS: &[u8] = b"#=();,'$*.E-0123456789\"\\{}[]:aTFXU\n ";

fn mutate(base: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut b = base.to_vec();
    for _ in 0..1 + rng.below(4) {
        if b.is_empty() {
            break;
        }
        let at = rng.below(b.len());
        match rng.below(5) {
            0 => b.truncate(at),
            1 => b[at] = TOKENS[rng.below(TOKENS.len())],
            2 => b.insert(at, TOKENS[rng.below(TOKENS.len())]),
            3 => {
                let end = (at + 1 + rng.below(64)).min(b.len());
                b.drain(at..end);
            }
            _ => {
                // Duplicate a slice elsewhere (repeated or shuffled entities).
                let end = (at + 1 + rng.below(200)).min(b.len());
                let piece = b[at..end].to_vec();
                let to = rng.below(b.len());
                b.splice(to..to, piece);
            }
        }
    }
    b
}

/// Mutates `base` `cases` times (BUBBLEMESH_MUTATION_CASES overrides) and checks `read`
/// never panics on the results.
fn no_panic_on(
    label: &str,
    base: &[u8],
    seed: u64,
    read: impl Fn(&[u8]) + std::panic::RefUnwindSafe,
    cases: usize,
) {
    let cases = std::env::var("BUBBLEMESH_MUTATION_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(cases);
    let dump = std::env::var("BUBBLEMESH_DUMP_FAILURES").ok();
    let mut rng = Rng(seed ^ label.len() as u64);
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let mut failures = Vec::new();
    for case in 0..cases {
        let bytes = mutate(base, &mut rng);
        if let Some(dir) = &dump {
            // Written first, so an abort (not a panic) leaves the culprit behind.
            let _ = std::fs::write(
                std::path::Path::new(dir).join(format!("{label}.current")),
                &bytes,
            );
        }
        if std::panic::catch_unwind(|| read(&bytes)).is_err() {
            if let Some(dir) = &dump {
                let _ = std::fs::write(
                    std::path::Path::new(dir).join(format!("{label}.{case}")),
                    &bytes,
                );
            }
            failures.push(case);
        }
    }
    std::panic::set_hook(hook);
    assert!(
        failures.is_empty(),
        "{label}: panics in mutation cases {failures:?} (deterministic: rerun to reproduce)"
    );
}

fn no_panic(name: &str, read: impl Fn(&[u8]) + std::panic::RefUnwindSafe, cases: usize) {
    let base = std::fs::read(fixture(name)).unwrap();
    no_panic_on(name, &base, 0x9E3779B97F4A7C15, read, cases);
}

#[test]
fn mutated_step_files_never_panic() {
    for name in [
        "holed_plate.step",
        "sphere.step",
        "torus.step",
        "assembly.step",
        "lofted.step",
        "cone.step",
    ] {
        no_panic(
            name,
            |b| {
                let _ = bubblemesh::io::step::read(b);
            },
            1000,
        );
    }
}

#[test]
fn mutated_patch_files_never_panic() {
    for name in [
        "mesh3_trimmed.json",
        "two_patches.json",
        "mesh5_domain.json",
    ] {
        no_panic(
            name,
            |b| {
                let _ = bubblemesh::io::patch::read(b);
            },
            1000,
        );
    }
}

/// The same on small real files from the corpus, when present: their writers' habits reach
/// code paths our fixtures do not.
#[test]
fn mutated_corpus_files_never_panic() {
    let Some(dir) = common::corpus() else {
        eprintln!("skipped: ../shared/step-corpus not found");
        return;
    };
    for name in [
        "sphere_fusion",
        "cone_fusion",
        "cubefillet_occ",
        "roundcube_freecad",
        "periodic_fusion",
        "torus_freecad",
        "dm1_asm_ideas9",
    ] {
        let base = std::fs::read(dir.join(format!("{name}.step"))).unwrap();
        no_panic_on(
            name,
            &base,
            0xD1B54A32D192ED03,
            |b| {
                let _ = bubblemesh::io::step::read(b);
            },
            150,
        );
    }
}
