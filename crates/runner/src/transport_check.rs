//! What an experiment's `--transport` allows, checked before anything starts: a
//! transport other than iceoryx2 carries the built-in controller on one host, and over
//! `local` the controller is no process of its own (nothing to fault, nothing to delay).

use crate::experiment::{ControllerSource, Experiment, RunMode};
use anyhow::{Result, bail};
use ipc_types::messages::Process;
use runtime::deploy::Transport;

pub(crate) fn check(e: &Experiment) -> Result<()> {
    let transport = e.transport;
    if transport == Transport::Iceoryx2 {
        return Ok(());
    }
    if e.mode == RunMode::Offline && transport == Transport::Uds {
        bail!(
            "--transport uds: --mode offline runs in one process over direct calls; the \
             socket needs --mode lockstep or realtime"
        );
    }
    if e.source != ControllerSource::Builtin {
        bail!(
            "--transport {transport}: an external controller speaks iceoryx2; other \
             transports carry the built-in controller only"
        );
    }
    if e.two_host.is_some() {
        bail!(
            "--transport {transport}: a two-host run carries its loop over the bridge (iceoryx2)"
        );
    }
    if transport == Transport::Local {
        if e.inject_delay.is_some() {
            bail!(
                "--inject-delay: over --transport local the controller is called in place, \
                 in the plant's thread; there is no answer to delay"
            );
        }
        if let Some(f) = e.faults.iter().find(|f| f.process == Process::Controller) {
            bail!(
                "fault {}:controller: over --transport local the controller runs in the \
                 plant's process; there is no controller process to signal",
                f.action_name()
            );
        }
    }
    Ok(())
}
