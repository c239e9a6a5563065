//! Parameter TOML loader: parse + validate, and valid parameters round-trip and build an
//! extractor.
#![no_main]
use libfuzzer_sys::fuzz_target;
use trunkline::params::Params;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(p) = Params::from_toml_str(text) {
        let back = Params::from_toml_str(&p.to_toml_string().expect("params serialise")).expect("valid params round-trip");
        assert_eq!(back, p);
        trunkline::trunk::Extractor::new(p).expect("validated params build an extractor");
    }
});
