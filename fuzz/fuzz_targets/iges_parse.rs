//! The IGES record parser on any bytes: a file or an error, never a panic or a hang.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = bubblemesh::io::iges::parse(data);
});
