use super::*;
use std::time::Instant;

fn temp_log(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hil-logs-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join("child.log")
}

#[test]
fn fifty_megabytes_of_output_are_followed_in_one_pass_and_the_last_line_kept() {
    let path = temp_log("big");
    let (log, mut file) = Log::open(&path, false, &[]).unwrap();
    let line = format!("{}\n", "x".repeat(49));
    let block = line.repeat(20_000);
    for _ in 0..50 {
        file.write_all(block.as_bytes()).unwrap();
    }
    writeln!(file, "error: last words").unwrap();
    // Closing reads to the end: a quadratic reader would take hours here, a linear one
    // well under the bound.
    let (sender, receiver) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut log = log;
        log.close();
        let _ = sender.send(log.last_message());
    });
    let last = receiver
        .recv_timeout(Duration::from_secs(60))
        .expect("the follower did not finish reading 50 MB");
    assert_eq!(last, "error: last words");
    let _ = std::fs::remove_dir_all(path.parent().unwrap());
}

#[test]
fn echo_stops_at_its_limit_long_lines_are_cut_and_the_rest_is_counted() {
    let tail = Arc::new(Mutex::new(VecDeque::new()));
    let mut lines = Lines::new(Some(Vec::new()), tail.clone());
    let line = format!("{}\n", "y".repeat(99));
    // Fed in odd-sized pieces: lines span chunks.
    let all = line.repeat(30_000);
    for piece in all.as_bytes().chunks(4093) {
        lines.feed(piece);
    }
    let long = 10 << 20;
    lines.feed(&vec![b'z'; long]);
    lines.finish(Path::new("/x/child.log"));
    let echoed = String::from_utf8(lines.echo.take().unwrap()).unwrap();
    let echoed: Vec<&str> = echoed.lines().collect();
    let forwarded = FORWARD_LIMIT_BYTES as usize / 100;
    assert_eq!(echoed.len(), forwarded + 1);
    assert!(echoed[..forwarded].iter().all(|l| l.len() == 99));
    let unforwarded = 30_000 - forwarded;
    let notice = format!(
        "hil: not forwarded: {} lines ({} bytes) beyond the first {FORWARD_LIMIT_BYTES} bytes, \
         and 0 bytes unread when the process ended; /x/child.log has all of it",
        unforwarded + 1,
        unforwarded * 100 + long + 1
    );
    assert_eq!(echoed[forwarded], notice);
    let tail = tail.lock().unwrap();
    assert_eq!(tail.len(), TAIL_LINES);
    let last = tail.back().unwrap();
    assert_eq!(
        *last,
        format!(
            "{} [hil: {} more bytes of this line cut]",
            "z".repeat(MAX_LINE_BYTES),
            long - MAX_LINE_BYTES
        )
    );
    assert_eq!(tail[TAIL_LINES - 2].len(), 99);
}

#[test]
fn a_backlog_after_the_end_is_passed_over_to_the_last_lines() {
    let tail = Arc::new(Mutex::new(VecDeque::new()));
    let mut lines = Lines::new(Some(Vec::new()), tail.clone());
    lines.feed(b"first\npart of a li");
    lines.skipped(1000);
    lines.feed(b"ne cut by the jump\nlast\n");
    lines.finish(Path::new("l"));
    let tail: Vec<String> = tail.lock().unwrap().iter().cloned().collect();
    assert_eq!(tail, ["first", "ne cut by the jump", "last"]);
    let echoed = String::from_utf8(lines.echo.take().unwrap()).unwrap();
    assert!(
        echoed.ends_with("and 1000 bytes unread when the process ended; l has all of it\n"),
        "{echoed}"
    );
}

/// (policy, allowed CPUs) of every thread of ours named `log-follower`.
fn followers() -> Vec<(i32, String)> {
    let mut found = Vec::new();
    for task in std::fs::read_dir("/proc/self/task").unwrap().flatten() {
        let dir = task.path();
        let comm = std::fs::read_to_string(dir.join("comm")).unwrap_or_default();
        if comm.trim() != "log-follower" {
            continue;
        }
        let tid: i32 = task.file_name().to_string_lossy().parse().unwrap();
        // SAFETY: sched_getscheduler reads a thread's policy.
        let policy = unsafe { libc::sched_getscheduler(tid) };
        let status = std::fs::read_to_string(dir.join("status")).unwrap_or_default();
        let cpus = status
            .lines()
            .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
            .unwrap_or("")
            .trim()
            .to_string();
        found.push((policy, cpus));
    }
    found
}

#[test]
fn the_follower_runs_sched_idle_off_the_loops_cpus() {
    let path = temp_log("sched");
    // SAFETY: sched_getaffinity fills the set we own.
    let cpus = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::sched_getaffinity(0, size_of::<libc::cpu_set_t>(), &mut set);
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect::<Vec<_>>()
    };
    let loop_cpu = cpus[0];
    let (mut log, _file) = Log::open(&path, false, &[loop_cpu]).unwrap();
    let start = Instant::now();
    let off_the_loop = |(policy, allowed): &(i32, String)| {
        *policy == libc::SCHED_IDLE
            && (cpus.len() == 1 || !allowed.split(',').any(|r| covers(r, loop_cpu)))
    };
    while !followers().iter().any(off_the_loop) {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "no follower SCHED_IDLE off cpu {loop_cpu}: {:?}",
            followers()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    log.close();
    let _ = std::fs::remove_dir_all(path.parent().unwrap());
}

/// Whether a `Cpus_allowed_list` range (`3` or `0-2`) covers `cpu`.
fn covers(range: &str, cpu: usize) -> bool {
    let mut bounds = range
        .split('-')
        .filter_map(|b| b.trim().parse::<usize>().ok());
    match (bounds.next(), bounds.next()) {
        (Some(lo), Some(hi)) => (lo..=hi).contains(&cpu),
        (Some(only), None) => only == cpu,
        _ => false,
    }
}
