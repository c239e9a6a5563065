//! Development harnesses of trunkline live in `examples/` here; run them from the
//! repository root with `cargo run --release -p trunkline-dev --example NAME`.
