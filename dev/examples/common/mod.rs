//! Shared by the examples (a folder without `main.rs`, so not an example itself).

/// The parameters of the TOML file named by the `PARAMS` environment variable, or the
/// defaults when it is not set (e.g. `PARAMS=cross.toml` with `[cross] enabled = true`).
pub fn params_from_env() -> anyhow::Result<trunkline::params::Params> {
    Ok(match std::env::var("PARAMS") {
        Ok(p) => trunkline::params::Params::from_toml_str(&std::fs::read_to_string(p)?)?,
        Err(_) => trunkline::params::Params::default(),
    })
}
