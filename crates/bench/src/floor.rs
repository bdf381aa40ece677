//! The floor: two processes spinning on one shared cache line, no library, no system
//! call. Whatever a transport adds to a round trip is measured against this.
//!
//! Layout of the shared file (`/dev/shm/hil-bench-floor-<pid>-<k>`, mode 0600, created by
//! the parent, `mmap(MAP_SHARED)` by both, removed at the end, also on error):
//!
//! - line 0: the two sequence words, `ping` (parent -> peer) and `pong` (peer -> parent),
//!   on the **same** 64-byte cache line: the "one shared cache line" target. Each hop
//!   is one transfer of that line from the writer's core to the spinning reader's.
//! - lines 1-3: the `State` slot (144 bytes), lines 4-5: the `Torque` slot (88 bytes), so
//!   the bytes of the framework's real messages cross the cores as in every other
//!   baseline. A slot is written before its sequence word is released and read after it
//!   is acquired.
//!
//! Why the slots need no lock: the protocol strictly alternates. The parent writes the
//! state slot only after acquiring `pong = i - 1`, which the peer released after it had
//! finished reading the state of round `i - 1`; the peer writes the torque slot only
//! after acquiring `ping = i`, which the parent released after it had finished reading
//! the torque of round `i - 1`. So every slot access happens-before the next one.

use crate::peer::{PathPeerArgs, PeerRole, Rounds};
use crate::{
    Conditions, LatencyResult, Peer, SpinBudget, bench_state, bench_torque, peer_setup,
    signal_ready, time_round_trips, unique_name, wait_for_parent_to_finish, warmup_rounds,
};
use anyhow::{Context, Result, bail};
use ipc_types::messages::{State, Torque};
use std::cell::UnsafeCell;
use std::os::fd::AsRawFd;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Files of this baseline are `/dev/shm/<SHM_PREFIX><pid>-<k>`.
pub const SHM_PREFIX: &str = "hil-bench-floor-";

/// The sequence words: both on one cache line.
#[repr(C, align(64))]
struct Signal {
    ping: AtomicU64,
    pong: AtomicU64,
}

/// A message slot on cache lines of its own.
#[repr(C, align(64))]
struct Slot<T>(UnsafeCell<T>);

#[repr(C)]
struct Shared {
    signal: Signal,
    state: Slot<State>,
    torque: Slot<Torque>,
}

const SHARED_SIZE: usize = std::mem::size_of::<Shared>();

/// A `MAP_SHARED` mapping of the file, unmapped on drop.
struct Mapping {
    ptr: *mut Shared,
}

impl Mapping {
    fn new(file: &std::fs::File) -> Result<Mapping> {
        let len = file.metadata()?.len();
        if len != SHARED_SIZE as u64 {
            bail!("shared file has {len} bytes, expected {SHARED_SIZE}");
        }
        // SAFETY: maps a file we hold open, of exactly SHARED_SIZE bytes.
        let ptr = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                SHARED_SIZE,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if ptr == libc::MAP_FAILED {
            bail!("mmap failed: {}", std::io::Error::last_os_error());
        }
        // mmap returns page-aligned memory, so the 64-byte alignment of `Shared` holds.
        Ok(Mapping {
            ptr: ptr as *mut Shared,
        })
    }

    fn shared(&self) -> &Shared {
        // SAFETY: the mapping is valid and of `Shared`'s size until drop. The file
        // starts zeroed (ftruncate), and all-zero is valid for atomics and for the
        // u64/f64/u32 fields of both messages.
        unsafe { &*self.ptr }
    }
}

impl Drop for Mapping {
    fn drop(&mut self) {
        // SAFETY: unmaps exactly what `new` mapped.
        unsafe { libc::munmap(self.ptr as *mut libc::c_void, SHARED_SIZE) };
    }
}

/// The shared file, removed on drop (on success and on error alike).
struct ShmFile {
    path: PathBuf,
    file: std::fs::File,
}

impl ShmFile {
    fn create() -> Result<ShmFile> {
        let path = PathBuf::from("/dev/shm").join(unique_name(SHM_PREFIX));
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(&path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        let shm = ShmFile { path, file };
        shm.file.set_len(SHARED_SIZE as u64)?;
        Ok(shm)
    }
}

impl Drop for ShmFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Round-trip latency of `n` ping-pongs on one shared cache line (plus the message
/// slots), after [`warmup_rounds`]`(n)` unrecorded ones.
pub fn measure(n: usize) -> Result<LatencyResult> {
    let shm = ShmFile::create()?;
    let map = Mapping::new(&shm.file)?;
    let conditions = Conditions::apply();
    let mut peer = Peer::spawn(&PeerRole::Floor(PathPeerArgs {
        path: shm.path.clone(),
        rounds: Rounds::on_peer_cpu(n),
    }))?;
    let report = peer.wait_ready()?;

    let shared = map.shared();
    let timing = time_round_trips(n, |i| {
        // SAFETY: our turn to write the state slot (see the module doc).
        unsafe { shared.state.0.get().write(bench_state(i)) };
        shared.signal.ping.store(i, Ordering::Release);
        let mut budget = SpinBudget::new();
        while shared.signal.pong.load(Ordering::Acquire) != i {
            if budget.exhausted() {
                bail!("the floor peer did not answer round {i}");
            }
            std::hint::spin_loop();
        }
        // SAFETY: the peer released `pong = i` after writing the torque slot.
        Ok(unsafe { shared.torque.0.get().read() })
    })?;
    peer.finish()?;
    Ok(conditions.ping_pong(
        "floor",
        &timing,
        &report,
        n,
        "sequence words ping/pong on one shared 64-byte line; State (144 B) and Torque \
         (88 B) copied through their own lines of the same MAP_SHARED file; both sides spin",
    ))
}

/// The peer: answer every ping with the torque for the state in the slot.
pub(crate) fn peer(path: &Path, n: usize, cpu: usize) -> Result<()> {
    let report = peer_setup(cpu);
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .with_context(|| format!("cannot open {}", path.display()))?;
    let map = Mapping::new(&file)?;
    let shared = map.shared();
    signal_ready(&report)?;
    for i in 1..=(warmup_rounds(n) + n) as u64 {
        let mut budget = SpinBudget::new();
        while shared.signal.ping.load(Ordering::Acquire) != i {
            if budget.exhausted() {
                bail!("no ping for round {i}");
            }
            std::hint::spin_loop();
        }
        // SAFETY: the parent released `ping = i` after writing the state slot, and
        // waits for `pong = i` before touching either slot again.
        let state = unsafe { shared.state.0.get().read() };
        unsafe { shared.torque.0.get().write(bench_torque(&state)) };
        shared.signal.pong.store(i, Ordering::Release);
    }
    wait_for_parent_to_finish();
    Ok(())
}
