//! A controller's gains: the `[controller.<section>]` table of its registry entry, parsed
//! into the entry's own type and checked by it (the scenario crate keeps the table as
//! TOML and does not know what is in it).

use crate::registry::ControllerError;
use scenario::Scenario;
use serde::de::DeserializeOwned;

/// A gain set read from its section.
pub trait Gains: DeserializeOwned {
    /// The first gain that breaks a rule, as its key in the section and the reason.
    fn check(&self) -> Result<(), (&'static str, String)>;
}

/// A gain that must be a positive number.
pub fn positive(key: &'static str, value: f64) -> Result<(), (&'static str, String)> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err((key, format!("must be a positive number, got {value}")))
    }
}

/// A gain that must be a finite number `>= 0`.
pub fn non_negative(key: &'static str, value: f64) -> Result<(), (&'static str, String)> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err((key, format!("must be a finite number >= 0, got {value}")))
    }
}

/// The gains of `[controller.<section>]` in `s`, `None` without that table; a table that
/// does not parse or a gain that breaks its rule is an error naming the field.
pub fn read<G: Gains>(s: &Scenario, section: &str) -> Result<Option<G>, ControllerError> {
    let Some(table) = s.controller.section(section) else {
        return Ok(None);
    };
    let gains: G = toml::Value::Table(table.clone())
        .try_into()
        .map_err(|e: toml::de::Error| ControllerError::BadSection {
            section: format!("controller.{section}"),
            message: e
                .message()
                .lines()
                .next()
                .unwrap_or("invalid")
                .trim()
                .to_string(),
        })?;
    gains
        .check()
        .map_err(|(key, reason)| ControllerError::InvalidGain {
            field: format!("controller.{section}.{key}"),
            reason,
        })?;
    Ok(Some(gains))
}

/// The gains if the table is present and valid, for the load-time warnings (which say
/// nothing about a table that building the controller rejects).
pub fn parsed<G: Gains>(s: &Scenario, section: &str) -> Option<G> {
    read(s, section).ok().flatten()
}
