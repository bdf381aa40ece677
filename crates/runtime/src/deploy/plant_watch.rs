//! What a controller process knows of its plant between states: the end of the run,
//! the plant's death, its silence. The built-in controller and the C client watch it
//! the same way.

use super::ControllerEnd;
use crate::cli::{ControllerArgs, OnPlantLoss};
use crate::delay::DelayInjector;
use crate::link;
use crate::peer_liveness::{PeerLiveness, PeerLoss};
use crate::schedule::serve::Supervision;
use anyhow::{Result, bail};
use ipc_types::messages::{EventKind, Process, State};
use std::time::Instant;

/// Why the watch ends serving.
#[derive(Debug, Clone, PartialEq)]
pub enum PlantGone {
    /// The plant announced the end of the run.
    RunEnded,
    /// The plant's process died or ended without ending the run (`pid N`, `gone`).
    Lost(String),
    /// No state for this many seconds, past the plant timeout.
    Silent(f64),
    /// No state from any plant within the start-up timeout: the whole message.
    NeverCame(String),
}

impl PlantGone {
    /// The end of serving as the controller's stats give it.
    pub fn reason(&self) -> String {
        match self {
            PlantGone::RunEnded => "run ended".to_string(),
            PlantGone::Lost(short) => format!("plant lost ({short})"),
            PlantGone::Silent(s) => format!("plant silent for {s:.1} s"),
            PlantGone::NeverCame(message) => message.clone(),
        }
    }
}

/// Ends serving when the plant ends the run, dies, or stays silent too long, and
/// reports a stall once.
pub struct PlantWatch {
    args: ControllerArgs,
    rate_hz: f64,
    injector: Option<DelayInjector>,
    last_seq: Option<u64>,
    last_heard: Instant,
    /// The looks at the plant's node (absent on a two-host run's controller host).
    plant: PeerLiveness,
    stall_reported: bool,
    loss_reported: bool,
}

impl PlantWatch {
    /// The end of the run and the plant's liveness are checked whenever no state came
    /// for this long (the plant waits for the goodbye, so this bounds its exit time).
    pub const CHECK_EVERY_NS: u64 = 20_000_000;

    /// The watch of a controller run as `args` say, at `rate_hz`; `instance_id` seeds
    /// the delay injector of `--inject-delay`.
    pub fn new(args: &ControllerArgs, rate_hz: f64, instance_id: u64) -> PlantWatch {
        PlantWatch {
            args: args.clone(),
            rate_hz,
            injector: args
                .inject_delay
                .map(|spec| DelayInjector::new(spec, instance_id)),
            last_seq: None,
            last_heard: Instant::now(),
            plant: PeerLiveness::default(),
            stall_reported: false,
            loss_reported: false,
        }
    }

    fn report(&self, port: &ControllerEnd, stalled: bool) -> Result<()> {
        let k = self.last_seq.unwrap_or(0);
        port.iox.send_event(link::event(
            Process::Controller,
            EventKind::PlantLost,
            k,
            k as f64 / self.rate_hz,
            u64::from(stalled),
        ))
    }

    /// One look at the plant while no state comes: `Some` when serving should end.
    pub fn check(&mut self, port: &mut ControllerEnd) -> Result<Option<PlantGone>> {
        if port.iox.run_ended()? {
            return Ok(Some(PlantGone::RunEnded));
        }
        let k = self.last_seq.unwrap_or(0);
        let lost = match self.plant.observe(port.link.peer(Process::Plant)?) {
            Some(PeerLoss::Died { pid }) => {
                Some((format!("process {pid} died"), format!("pid {pid}")))
            }
            Some(PeerLoss::Vanished) => {
                // A plant that ended the run between the looks is not lost.
                if port.iox.run_ended()? {
                    return Ok(Some(PlantGone::RunEnded));
                }
                Some((
                    "its process ended without ending the run".to_string(),
                    "gone".to_string(),
                ))
            }
            None => None,
        };
        if let Some((how, short)) = lost {
            if !self.loss_reported {
                self.loss_reported = true;
                self.report(port, false)?;
                crate::say!("controller: plant lost: {how} after cycle {k}");
            }
            if self.args.on_plant_loss == OnPlantLoss::Exit {
                return Ok(Some(PlantGone::Lost(short)));
            }
        }
        let silent = self.last_heard.elapsed().as_secs_f64();
        let run = &self.args.run;
        match self.last_seq {
            None if silent > run.startup_timeout => {
                return Ok(Some(PlantGone::NeverCame(format!(
                    "no state from a plant within {:.1} s (run id `{}`): is the plant running?",
                    run.startup_timeout, run.run_id
                ))));
            }
            None => {}
            Some(_) if silent > self.args.plant_timeout => {
                if self.args.on_plant_loss == OnPlantLoss::Exit {
                    return Ok(Some(PlantGone::Silent(silent)));
                }
                bail!(
                    "no state from the plant for {silent:.1} s (run id `{}`): giving up",
                    run.run_id
                );
            }
            Some(_) if silent > self.args.plant_silence && !self.stall_reported => {
                // A stopped plant is still "alive" to iceoryx2: only the silence shows it.
                self.stall_reported = true;
                self.report(port, true)?;
                crate::say!(
                    "controller: plant silent for {:.0} ms after cycle {k} (stalled?)",
                    silent * 1e3
                );
            }
            Some(_) => {}
        }
        Ok(None)
    }
}

impl Supervision<ControllerEnd> for PlantWatch {
    fn before_send(&mut self) {
        if let Some(injector) = self.injector.as_mut() {
            injector.delay();
        }
    }

    fn answered(&mut self, port: &mut ControllerEnd, state: &State) {
        if self.last_seq.is_none() {
            // One look after the first answer: whether the plant's node is on this host
            // at all, so its absence can later mean a death rather than another host.
            if let Ok(look) = port.link.peer(Process::Plant) {
                let _ = self.plant.observe(look);
            }
        }
        self.last_heard = Instant::now();
        self.stall_reported = false;
        self.last_seq = Some(state.seq);
    }

    fn idle(&mut self, port: &mut ControllerEnd) -> Result<Option<String>> {
        match self.check(port)? {
            Some(PlantGone::NeverCame(message)) => bail!("{message}"),
            gone => Ok(gone.map(|g| g.reason())),
        }
    }
}
