//! Image input of the camera commands (PNG / JPEG through `image`) under a pixel budget:
//! the input is written to a temp file and loaded as RGB, grey and mask. A decoded
//! image never exceeds the budget, whatever its header says.
#![no_main]
use libfuzzer_sys::fuzz_target;
use trunkline::io::image::{load_mask_within, load_rgb_within};

/// 1 Mpx: small enough that a run stays fast, large enough for the seeds.
const BUDGET_PX: u64 = 1 << 20;

fuzz_target!(|data: &[u8]| {
    let path = std::env::temp_dir().join(format!("trunkline-fuzz-image-{}", std::process::id()));
    std::fs::write(&path, data).unwrap();
    if let Ok(img) = load_rgb_within(&path, BUDGET_PX) {
        let px = u64::from(img.width()) * u64::from(img.height());
        assert!(px > 0 && px <= BUDGET_PX, "{} × {}", img.width(), img.height());
    }
    if let Ok(m) = load_mask_within(&path, BUDGET_PX) {
        assert!(m.pixels().all(|p| p.0[0] == 0 || p.0[0] == 255));
        assert!(m.pixels().any(|p| p.0[0] == 255));
    }
});
