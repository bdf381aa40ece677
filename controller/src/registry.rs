//! Every controller the framework ships, in one table: its name, what it is, the
//! scenario section with its gains, how it builds its cycle (parsing and checking its own
//! gains), its load-time warnings, and whether the paper study compares it. The CLI help,
//! the controller binary, `hil compare` and the tests all read this table; adding a
//! controller is one file (its observer or cycle, with its gain type) and one entry here,
//! or one [`register`] call at run time.

use crate::conditions;
use crate::cycle::{Cycle, ObserverLaw};
use crate::gains::{self, Gains};
use crate::nominal::Nominal;
use crate::observer::{
    Leso, LesoGains, Ndob, NdobGains, NoObserver, Observer, Smdob, SmdobGains, SmdobImplicit, Sto,
    StoGains,
};
use crate::trajectory::Reference;
use scenario::{Scenario, Warning};
use std::sync::RwLock;

/// One controller.
pub struct Entry {
    pub name: &'static str,
    /// One line for help texts.
    pub summary: &'static str,
    /// The `[controller.<section>]` holding its gains, if it has any.
    pub section: Option<&'static str>,
    /// Its cycle for a scenario: reads its gains with [`Setup::gains`].
    pub build: fn(&Setup) -> Result<Box<dyn Cycle>, ControllerError>,
    /// The gain checks printed at load.
    pub warnings: fn(&Scenario) -> Vec<Warning>,
    /// Part of the paper study (`hil compare`).
    pub in_compare: bool,
}

/// What an entry builds its cycle from: the scenario, and its own gain section.
pub struct Setup<'a> {
    pub scenario: &'a Scenario,
    entry: &'a Entry,
}

impl Setup<'_> {
    pub fn dof(&self) -> usize {
        self.scenario.dof()
    }

    /// The entry's gains, parsed and checked: an error names the field, or the section
    /// when the scenario lacks it.
    pub fn gains<G: Gains>(&self) -> Result<G, ControllerError> {
        let missing = || ControllerError::MissingSection {
            controller: self.entry.name.to_string(),
            section: self.entry.section.unwrap_or("?"),
        };
        let section = self.entry.section.ok_or_else(missing)?;
        gains::read(self.scenario, section)?.ok_or_else(missing)
    }

    /// The tracking law of Eq. (8) with `observer`, on the scenario's reference, nominal
    /// model, law gains and period.
    pub fn with_observer(&self, observer: impl Observer + 'static) -> Box<dyn Cycle> {
        let c = &self.scenario.controller;
        Box::new(ObserverLaw::new(
            Reference::new(&c.reference),
            Nominal::from_config(&c.nominal),
            c.law,
            Box::new(observer),
            self.scenario.period_s(),
        ))
    }
}

pub const CONTROLLERS: &[Entry] = &[
    Entry {
        name: "pd",
        summary: "the law without an observer (dhat = 0): the paper's \"without SMDOB\"",
        section: None,
        build: |s| Ok(s.with_observer(NoObserver::new())),
        warnings: conditions::none,
        in_compare: true,
    },
    Entry {
        name: "smdob",
        summary: "sliding-mode disturbance observer, Eqs. (10)-(11), explicit Euler (the paper's form)",
        section: Some("smdob"),
        build: |s| Ok(s.with_observer(Smdob::new(s.dof(), s.gains::<SmdobGains>()?))),
        warnings: conditions::smdob_explicit,
        in_compare: true,
    },
    Entry {
        name: "smdob-implicit",
        summary: "the same SMDOB with its sign term discretised implicitly (no chattering)",
        section: Some("smdob"),
        build: |s| Ok(s.with_observer(SmdobImplicit::new(s.dof(), s.gains::<SmdobGains>()?))),
        warnings: conditions::smdob_implicit,
        in_compare: true,
    },
    Entry {
        name: "leso",
        summary: "linear extended state observer, bandwidth w0",
        section: Some("leso"),
        build: |s| Ok(s.with_observer(Leso::new(s.dof(), s.gains::<LesoGains>()?))),
        warnings: conditions::leso,
        in_compare: true,
    },
    Entry {
        name: "sto",
        summary: "super-twisting observer",
        section: Some("sto"),
        build: |s| Ok(s.with_observer(Sto::new(s.dof(), s.gains::<StoGains>()?))),
        warnings: conditions::sto,
        in_compare: true,
    },
    Entry {
        name: "ndob",
        summary: "nonlinear disturbance observer (Chen et al. 2000)",
        section: Some("ndob"),
        build: |s| Ok(s.with_observer(Ndob::new(s.dof(), s.gains::<NdobGains>()?))),
        warnings: conditions::ndob,
        in_compare: true,
    },
];

/// Controllers added by [`register`], after the shipped ones.
static REGISTERED: RwLock<Vec<&'static Entry>> = RwLock::new(Vec::new());

/// A name or scenario that does not give a controller.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    #[error("unknown controller `{name}`; known controllers: {known}")]
    UnknownController { name: String, known: String },
    #[error("controller `{controller}` needs a [controller.{section}] section in the scenario")]
    MissingSection {
        controller: String,
        section: &'static str,
    },
    #[error(
        "`controller.{section}`: no controller has gains in this section; known sections: {known}"
    )]
    UnknownSection { section: String, known: String },
    #[error("`{section}`: {message}")]
    BadSection { section: String, message: String },
    #[error("invalid field `{field}`: {reason}")]
    InvalidGain { field: String, reason: String },
    #[error("a controller named `{0}` is already registered")]
    NameTaken(String),
}

/// Every entry: the shipped table, then the registered ones.
pub fn entries() -> Vec<&'static Entry> {
    let registered = REGISTERED.read().unwrap_or_else(|e| e.into_inner());
    CONTROLLERS
        .iter()
        .chain(registered.iter().copied())
        .collect()
}

/// Adds a controller for the rest of the process (a test's, or a program's that embeds
/// the framework); its name must be new.
pub fn register(entry: Entry) -> Result<&'static Entry, ControllerError> {
    let mut registered = REGISTERED.write().unwrap_or_else(|e| e.into_inner());
    let taken = CONTROLLERS
        .iter()
        .chain(registered.iter().copied())
        .any(|e| e.name == entry.name);
    if taken {
        return Err(ControllerError::NameTaken(entry.name.to_string()));
    }
    let entry: &'static Entry = Box::leak(Box::new(entry));
    registered.push(entry);
    Ok(entry)
}

/// The names, in table order.
pub fn names() -> impl Iterator<Item = &'static str> {
    entries().into_iter().map(|e| e.name)
}

/// The entry called `name`.
pub fn find(name: &str) -> Result<&'static Entry, ControllerError> {
    entries()
        .into_iter()
        .find(|e| e.name == name)
        .ok_or_else(|| ControllerError::UnknownController {
            name: name.to_string(),
            known: names().collect::<Vec<_>>().join(", "),
        })
}

impl Entry {
    /// Its cycle for scenario `s`: its gains checked, or the error naming the field or
    /// the section it lacks.
    pub fn build(&self, s: &Scenario) -> Result<Box<dyn Cycle>, ControllerError> {
        (self.build)(&Setup {
            scenario: s,
            entry: self,
        })
    }
}

/// Every gain section of `s` belongs to a controller and holds valid gains (whichever
/// controller runs, as a scenario with a bad gain is a bad scenario).
pub fn check_sections(s: &Scenario) -> Result<(), ControllerError> {
    let all = entries();
    for (section, _) in s.controller.sections() {
        let Some(owner) = all.iter().find(|e| e.section == Some(section)) else {
            let mut known: Vec<&str> = all.iter().filter_map(|e| e.section).collect();
            known.dedup();
            return Err(ControllerError::UnknownSection {
                section: section.to_string(),
                known: known.join(", "),
            });
        };
        owner.build(s)?;
    }
    Ok(())
}

/// The load-time warnings of controller `name` on `s` (none for an unknown name: building
/// it reports that).
pub fn warnings(s: &Scenario, name: &str) -> Vec<Warning> {
    find(name).map_or_else(|_| Vec::new(), |e| (e.warnings)(s))
}

/// `name: summary` lines for help texts.
pub fn help() -> String {
    entries()
        .iter()
        .map(|e| format!("{}: {}", e.name, e.summary))
        .collect::<Vec<_>>()
        .join("\n")
}
