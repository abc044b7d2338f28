//! The trimmed-patch JSON reader on any bytes, then the topology checker: a model or an
//! error naming the patch; never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(model) = bubblemesh::io::patch::read(data) {
        let _ = model.check();
    }
});
