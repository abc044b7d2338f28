//! The IGES reader whole (records, entities, sewing, loops) on any bytes, then the topology
//! checker on what was read: errors, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(model) = bubblemesh::io::iges::read(data, bubblemesh::io::iges::Sew::Auto) {
        let _ = model.check();
        let _ = model.face_extents();
    }
});
