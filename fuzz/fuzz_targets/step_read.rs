//! Parser and decoder together (STEP bytes to a B-rep model), then the topology checker on
//! what was read: errors, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(model) = bubblemesh::io::step::read(data) {
        let _ = model.check();
        let _ = model.face_extents();
    }
});
