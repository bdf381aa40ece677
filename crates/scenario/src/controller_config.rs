//! The scenario's `[controller]` section: what every controller shares (nominal model,
//! law gains, reference) and one table per controller that has gains of its own, kept as
//! TOML. The controller registry's entry that owns a table parses and checks it; this
//! crate does not know what is in it.

use crate::schema::{LawGains, NominalConfig, Signal};
use serde::de::{self, MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// What the controller knows: nominal model, gains of the law, the reference, and the
/// gain tables of the controllers (`[controller.<section>]`, e.g. `[controller.smdob]`).
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerConfig {
    pub nominal: NominalConfig,
    pub law: LawGains,
    /// Desired joint trajectory q_d(t), one signal per joint.
    pub reference: Vec<Signal>,
    /// Every other table, by name: `(section name, table)`.
    sections: Vec<(String, toml::Table)>,
}

impl ControllerConfig {
    /// A config without gain tables.
    pub fn new(nominal: NominalConfig, law: LawGains, reference: Vec<Signal>) -> Self {
        ControllerConfig {
            nominal,
            law,
            reference,
            sections: Vec::new(),
        }
    }

    /// The table `[controller.<name>]`, if the scenario has it.
    pub fn section(&self, name: &str) -> Option<&toml::Table> {
        self.sections
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, t)| t)
    }

    /// The gain tables, by name.
    pub fn sections(&self) -> impl Iterator<Item = (&str, &toml::Table)> {
        self.sections.iter().map(|(n, t)| (n.as_str(), t))
    }

    /// Sets `[controller.<name>]`, replacing a table of that name.
    pub fn set_section(&mut self, name: &str, table: toml::Table) {
        match self.sections.iter_mut().find(|(n, _)| n == name) {
            Some((_, t)) => *t = table,
            None => {
                self.sections.push((name.to_string(), table));
                self.sections.sort_by(|a, b| a.0.cmp(&b.0));
            }
        }
    }

    /// Removes `[controller.<name>]`, if present.
    pub fn remove_section(&mut self, name: &str) {
        self.sections.retain(|(n, _)| n != name);
    }
}

impl Serialize for ControllerConfig {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(3 + self.sections.len()))?;
        map.serialize_entry("nominal", &self.nominal)?;
        map.serialize_entry("law", &self.law)?;
        map.serialize_entry("reference", &self.reference)?;
        for (name, table) in &self.sections {
            map.serialize_entry(name, table)?;
        }
        map.end()
    }
}

impl<'de> Deserialize<'de> for ControllerConfig {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<ControllerConfig, D::Error> {
        struct Fields;
        impl<'de> Visitor<'de> for Fields {
            type Value = ControllerConfig;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("the [controller] table")
            }
            fn visit_map<A: MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<ControllerConfig, A::Error> {
                let (mut nominal, mut law, mut reference) = (None, None, None);
                let mut sections = Vec::new();
                while let Some(key) = map.next_key::<String>()? {
                    match key.as_str() {
                        "nominal" => nominal = Some(map.next_value()?),
                        "law" => law = Some(map.next_value()?),
                        "reference" => reference = Some(map.next_value()?),
                        _ => match map.next_value::<toml::Value>()? {
                            toml::Value::Table(t) => sections.push((key, t)),
                            other => {
                                return Err(de::Error::custom(format!(
                                    "`controller.{key}` must be a table of a controller's gains, got {}",
                                    other.type_str()
                                )));
                            }
                        },
                    }
                }
                sections.sort_by(|a: &(String, toml::Table), b| a.0.cmp(&b.0));
                Ok(ControllerConfig {
                    nominal: nominal.ok_or_else(|| de::Error::missing_field("nominal"))?,
                    law: law.ok_or_else(|| de::Error::missing_field("law"))?,
                    reference: reference.ok_or_else(|| de::Error::missing_field("reference"))?,
                    sections,
                })
            }
        }
        d.deserialize_map(Fields)
    }
}
