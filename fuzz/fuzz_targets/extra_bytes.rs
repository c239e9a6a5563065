//! Extra Bytes VLR descriptor parser and the per-point readers of each parsed type.
#![no_main]
use libfuzzer_sys::fuzz_target;
use trunkline::io::extra_bytes::ExtraBytes;

fuzz_target!(|data: &[u8]| {
    if let Ok(eb) = ExtraBytes::parse(data) {
        let len = eb.record_len();
        let rec = vec![0xA5u8; len];
        for f in &eb.fields {
            if f.kind.is_scalar() {
                let b = &rec[f.offset..];
                let _ = f.kind.read_f64(b);
                let _ = f.kind.read_index(b);
                let _ = f.read_f64(b);
                let _ = f.read_index(b);
            }
        }
        let _ = eb.find_row();
        let _ = eb.find("column");
    }
});
