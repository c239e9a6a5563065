//! The trunks of the bundled scans, as `trunkline extract FILE --format csv` writes them,
//! are pinned in `tests/golden/`. A refactor must leave them byte-identical; a change of
//! the method that moves them regenerates them with `TRUNKLINE_BLESS=1 cargo test --release
//! --test golden` and says why in its commit.

use std::path::Path;
use std::process::Command;

#[test]
fn bundled_scans_give_the_pinned_trunks() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let bless = std::env::var_os("TRUNKLINE_BLESS").is_some_and(|v| v == "1");
    let mut changed = Vec::new();
    for name in ["normal", "cluttered", "sloped"] {
        let out = Command::new(env!("CARGO_BIN_EXE_trunkline"))
            .current_dir(root)
            .args(["extract", &format!("scans/{name}.laz"), "--format", "csv"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let golden = root.join(format!("tests/golden/{name}.csv"));
        if bless {
            std::fs::write(&golden, &out.stdout).unwrap();
            continue;
        }
        let want = std::fs::read(&golden).unwrap();
        if out.stdout != want {
            changed.push(format!(
                "{name}:\n--- pinned\n{}\n--- now\n{}",
                String::from_utf8_lossy(&want),
                String::from_utf8_lossy(&out.stdout)
            ));
        }
    }
    assert!(
        changed.is_empty(),
        "trunks changed:\n{}",
        changed.join("\n")
    );
}
