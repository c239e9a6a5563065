//! One mechanism for every module's parameters: range checks whose errors name the field
//! as it appears in TOML (`stage.field`), and one TOML loader and writer.
//!
//! A parameter struct implements [`Validate`] with the checks below; [`from_toml_str`]
//! parses it (unknown keys are an error when the struct says `deny_unknown_fields`, as
//! all of ours do) and validates it; [`to_toml_string`] writes every value.

use crate::{Error, Result};

/// A parameter struct whose values can be checked.
pub trait Validate {
    /// Checks every field; the error names the first one out of range.
    fn validate(&self) -> Result<()>;
}

/// `v` must be finite and above zero.
pub fn positive(name: &str, v: f64) -> Result<()> {
    ensure(
        v.is_finite() && v > 0.0,
        name,
        format!("must be a positive number, got {v}"),
    )
}

/// `v` must be finite and at least zero.
pub fn non_negative(name: &str, v: f64) -> Result<()> {
    ensure(
        v.is_finite() && v >= 0.0,
        name,
        format!("must be zero or positive, got {v}"),
    )
}

/// `v` must be finite and within `[lo, hi]`.
pub fn in_range(name: &str, v: f64, lo: f64, hi: f64) -> Result<()> {
    ensure(
        v.is_finite() && v >= lo && v <= hi,
        name,
        format!("{v} is outside [{lo}, {hi}]"),
    )
}

/// A budget (iterations, steps, samples) must be within `[lo, hi]`.
pub fn budget(name: &str, v: u64, lo: u64, hi: u64) -> Result<()> {
    ensure(
        (lo..=hi).contains(&v),
        name,
        format!("{v} is outside [{lo}, {hi}] (a budget: it bounds the run time)"),
    )
}

/// A parameter error naming `name` unless `ok`.
pub fn ensure(ok: bool, name: &str, message: impl Into<String>) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::param(name, message))
    }
}

/// Parses TOML into `T`, fields left out taking their defaults, and validates it.
pub fn from_toml_str<T>(text: &str) -> Result<T>
where
    T: serde::de::DeserializeOwned + Validate,
{
    let p: T = toml::from_str(text).map_err(|e| Error::param("toml", e.to_string()))?;
    p.validate()?;
    Ok(p)
}

/// Every value of `p` as TOML.
pub fn to_toml_string<T: serde::Serialize>(p: &T) -> Result<String> {
    toml::to_string(p).map_err(|e| Error::param("toml", e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    #[serde(default, deny_unknown_fields)]
    struct Demo {
        width_m: f64,
        share: f64,
    }

    impl Default for Demo {
        fn default() -> Self {
            Demo {
                width_m: 1.0,
                share: 0.5,
            }
        }
    }

    impl Validate for Demo {
        fn validate(&self) -> Result<()> {
            positive("demo.width_m", self.width_m)?;
            in_range("demo.share", self.share, 0.0, 1.0)
        }
    }

    #[test]
    fn checks_name_the_field_and_the_value() {
        assert!(positive("a", 1e-9).is_ok());
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = positive("a.b", bad).unwrap_err();
            assert!(
                matches!(&e, Error::Param { name, .. } if name == "a.b"),
                "{e}"
            );
        }
        assert!(non_negative("a", 0.0).is_ok());
        assert!(non_negative("a", -0.0).is_ok());
        assert!(non_negative("a", -1e-12).is_err());
        assert!(in_range("a", 1.0, 0.0, 1.0).is_ok());
        assert!(in_range("a", 1.0 + 1e-12, 0.0, 1.0).is_err());
        assert!(in_range("a", f64::NAN, 0.0, 1.0).is_err());
        assert_eq!(
            in_range("x", 2.0, 0.0, 1.0).unwrap_err().to_string(),
            "invalid parameter `x`: 2 is outside [0, 1]"
        );
    }

    #[test]
    fn toml_round_trips_fills_defaults_and_rejects_bad_values() {
        let d = Demo::default();
        let back: Demo = from_toml_str(&to_toml_string(&d).unwrap()).unwrap();
        assert_eq!(back, d);
        let partial: Demo = from_toml_str("share = 0.25").unwrap();
        assert_eq!(partial.width_m, 1.0);
        assert_eq!(partial.share, 0.25);
        let e = from_toml_str::<Demo>("share = 2.0").unwrap_err();
        assert!(matches!(&e, Error::Param { name, .. } if name == "demo.share"));
        let e = from_toml_str::<Demo>("colour = 1").unwrap_err();
        assert!(
            matches!(&e, Error::Param { name, .. } if name == "toml"),
            "{e}"
        );
    }
}
