//! Peak resident memory, from the kernel's own accounting (Linux; None elsewhere).
//!
//! In-process, a file meshed alone gets its own peak: the kernel's high-water mark is reset
//! before it (`/proc/self/clear_refs`, 5) and read after (`VmHWM`). An isolated child's peak is
//! its `ru_maxrss`, read by the parent when it reaps the child.

/// Resets this process's peak resident set to its current size; false where it cannot.
pub fn reset_peak() -> bool {
    cfg!(target_os = "linux") && std::fs::write("/proc/self/clear_refs", b"5").is_ok()
}

/// This process's peak resident set since start or the last [`reset_peak`], bytes.
pub fn peak() -> Option<u64> {
    status_kib("/proc/self/status", "VmHWM:").map(|k| k * 1024)
}

/// The resident set of process `pid` now, bytes.
pub fn resident(pid: u32) -> Option<u64> {
    status_kib(&format!("/proc/{pid}/status"), "VmRSS:").map(|k| k * 1024)
}

/// A `kB` field of a `/proc/*/status` file.
fn status_kib(path: &str, field: &str) -> Option<u64> {
    let text = std::fs::read_to_string(path).ok()?;
    let line = text.lines().find(|l| l.starts_with(field))?;
    line[field.len()..]
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()
}

/// A size given as bytes with an optional K, M, G or T suffix (powers of 1024), e.g. `4G`.
pub fn parse_size(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let (digits, unit) = match t.char_indices().find(|(_, c)| c.is_ascii_alphabetic()) {
        Some((i, _)) => t.split_at(i),
        None => (t, ""),
    };
    let scale: u64 = match unit
        .to_ascii_uppercase()
        .trim_end_matches("IB")
        .trim_end_matches('B')
    {
        "" => 1,
        "K" => 1 << 10,
        "M" => 1 << 20,
        "G" => 1 << 30,
        "T" => 1 << 40,
        _ => {
            return Err(format!(
                "'{s}' is not a size (bytes, or a number with K, M, G or T)"
            ));
        }
    };
    let n: f64 = digits
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a size (bytes, or a number with K, M, G or T)"))?;
    if !(n > 0.0 && n.is_finite()) {
        return Err(format!("a size must be positive, not '{s}'"));
    }
    Ok((n * scale as f64) as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_binary_suffixes() {
        assert_eq!(parse_size("4096"), Ok(4096));
        assert_eq!(parse_size("2K"), Ok(2048));
        assert_eq!(parse_size("1.5G"), Ok(3 << 29));
        assert_eq!(parse_size("300MiB"), Ok(300 << 20));
        assert!(parse_size("-1G").is_err());
        assert!(parse_size("lots").is_err());
    }

    /// Touching 64 MiB raises the measured peak by about that much (on Linux; elsewhere
    /// nothing is measured and the test says so by passing on None).
    #[test]
    fn peak_follows_an_allocation() {
        let (Some(_), true) = (peak(), reset_peak()) else {
            return;
        };
        let before = peak().unwrap();
        let block = vec![1u8; 64 << 20];
        std::hint::black_box(&block);
        let after = peak().unwrap();
        assert!(after >= before + (60 << 20), "{before} -> {after}");
        assert!(resident(std::process::id()).unwrap() > 60 << 20);
    }
}
