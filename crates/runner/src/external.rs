//! A controller or a plant that is not built in: the user's command, started by the
//! supervisor in place of the `controller` (or `plant`) binary, or a controller started
//! by hand that the run waits for. Either speaks the message contract (docs/CONTRACT.md) and learns its run from
//! the environment `runtime::external_env` builds; the supervisor applies the real-time
//! knobs to the command's process from outside, since it cannot be given our options.

use runtime::realtime::RealtimeRequest;
use std::path::{Path, PathBuf};

pub use runtime::external_env::{
    BIN_ENV, INJECT_DELAY_ENV, MLOCKALL_ENV, MODE_ENV, OUT_ENV, RUN_ID_ENV, SCENARIO_ENV,
    STARTUP_TIMEOUT_ENV, WAIT_ENV, environment, plant_environment, plant_variables,
};

/// The environment as shell assignments, for the message that tells a user how to start
/// a controller by hand.
pub fn shell_assignments(env: &[(String, String)]) -> String {
    env.iter()
        .map(|(k, v)| format!("{k}={}", shell_quote(v)))
        .collect::<Vec<_>>()
        .join(" ")
}

fn shell_quote(value: &str) -> String {
    if !value.is_empty()
        && value
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-:+=,".contains(c))
    {
        value.to_string()
    } else {
        format!("'{}'", value.replace('\'', r"'\''"))
    }
}

/// Splits a command into words as a shell would (blanks separate words; `'...'` is
/// literal; `"..."` keeps blanks and takes `\"`, `\\`; `\` escapes one character), but
/// runs no shell: no expansion, pipes or `&&`. The first word is the program, which then
/// is the process the supervisor signals for the run's faults. `what` names the command
/// in an error (`the controller command`).
pub fn split_command(command: &str, what: &str) -> Result<Vec<String>, String> {
    let mut words = Vec::new();
    let mut word: Option<String> = None;
    let mut chars = command.chars();
    while let Some(c) = chars.next() {
        match c {
            c if c.is_whitespace() => {
                if let Some(w) = word.take() {
                    words.push(w);
                }
            }
            '\'' => {
                let w = word.get_or_insert_with(String::new);
                loop {
                    match chars.next() {
                        Some('\'') => break,
                        Some(c) => w.push(c),
                        None => return Err(format!("command `{command}`: unterminated '")),
                    }
                }
            }
            '"' => {
                let w = word.get_or_insert_with(String::new);
                loop {
                    match chars.next() {
                        Some('"') => break,
                        Some('\\') => match chars.next() {
                            Some(c @ ('"' | '\\')) => w.push(c),
                            Some(c) => {
                                w.push('\\');
                                w.push(c);
                            }
                            None => return Err(format!("command `{command}`: unterminated \"")),
                        },
                        Some(c) => w.push(c),
                        None => return Err(format!("command `{command}`: unterminated \"")),
                    }
                }
            }
            '\\' => match chars.next() {
                Some(c) => word.get_or_insert_with(String::new).push(c),
                None => return Err(format!("command `{command}` ends with a lone \\")),
            },
            c => word.get_or_insert_with(String::new).push(c),
        }
    }
    words.extend(word);
    if words.is_empty() {
        return Err(format!("{what} is empty"));
    }
    Ok(words)
}

/// The program a command's first word names: a path as given, or found on `PATH`.
/// `what` names the command in an error.
pub fn find_program(program: &str, what: &str) -> Result<PathBuf, String> {
    let executable = |p: &Path| {
        use std::os::unix::fs::PermissionsExt;
        p.metadata()
            .is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    };
    if program.contains('/') {
        let path = PathBuf::from(program);
        return if executable(&path) {
            Ok(path)
        } else {
            Err(format!("{what}: `{program}` is not an executable file"))
        };
    }
    std::env::var_os("PATH")
        .iter()
        .flat_map(std::env::split_paths)
        .map(|dir| dir.join(program))
        .find(|p| executable(p))
        .ok_or_else(|| format!("{what}: `{program}` is not found on PATH"))
}

/// What the summary calls the command's controller: the file name of its last word
/// (`python3 examples/python/smdob.py` is `smdob.py`).
pub fn label(words: &[String]) -> String {
    let last = words.last().map_or("external", String::as_str);
    Path::new(last)
        .file_name()
        .map_or(last.to_string(), |n| n.to_string_lossy().into_owned())
}

/// The built-in controller a command's label stands for (`smdob.py` for `smdob`), the
/// fault-free reference of its fault report.
pub fn builtin_counterpart(label: &str) -> Option<&'static str> {
    let stem = Path::new(label)
        .file_stem()?
        .to_string_lossy()
        .replace('_', "-");
    controller::registry::find(&stem).ok().map(|e| e.name)
}

/// Applies pinning, SCHED_FIFO and a 1 ns timer slack to process `pid` from outside (a
/// foreign process cannot be given our options). Returns one line per knob, granted or
/// refused. The PM QoS request is system-wide and held by the plant; memory can only be
/// locked by the process itself (`HIL_MLOCKALL`).
pub fn apply_realtime(pid: u32, request: &RealtimeRequest) -> Vec<Result<String, String>> {
    let os_error = || std::io::Error::last_os_error().to_string();
    let pid_t = pid as libc::pid_t;
    let mut lines = Vec::new();
    if let Some(cpu) = request.cpu {
        lines.push(if cpu >= libc::CPU_SETSIZE as usize {
            Err(format!("cpu {cpu} is out of range"))
        } else {
            // SAFETY: cpu_set_t is plain data and cpu is within its bounds.
            unsafe {
                let mut set: libc::cpu_set_t = std::mem::zeroed();
                libc::CPU_SET(cpu, &mut set);
                if libc::sched_setaffinity(pid_t, size_of::<libc::cpu_set_t>(), &set) == 0 {
                    Ok(format!("pinned to cpu {cpu}"))
                } else {
                    Err(format!("cannot pin to cpu {cpu}: {}", os_error()))
                }
            }
        });
    }
    if let Some(priority) = request.fifo_priority {
        let param = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: a valid sched_param for another process's main thread.
        lines.push(
            if unsafe { libc::sched_setscheduler(pid_t, libc::SCHED_FIFO, &param) } == 0 {
                Ok(format!("SCHED_FIFO {priority}"))
            } else {
                Err(format!(
                    "SCHED_FIFO priority {priority} refused: {} (needs root or CAP_SYS_NICE)",
                    os_error()
                ))
            },
        );
    }
    // The default 50 us slack would smear every sleep of its wait.
    let slack = format!("/proc/{pid}/timerslack_ns");
    lines.push(match std::fs::write(&slack, "1") {
        Ok(()) => Ok("timer slack 1 ns".to_string()),
        Err(e) => Err(format!("timer slack unchanged: {e}")),
    });
    if request.cpu_dma_latency_us.is_some() {
        lines.push(Ok(
            "PM QoS held by the plant (it is system-wide)".to_string()
        ));
    }
    lines
}

/// What a user starting a controller by hand is told: the environment to give it.
pub fn by_hand_instructions(env: &[(String, String)], timeout_s: f64) -> String {
    format!(
        "hil: waiting up to {timeout_s:.0} s for a controller started by hand; start it with\n  \
         {} python3 examples/python/smdob.py\n(or any program speaking docs/CONTRACT.md)",
        shell_assignments(env)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_split_into_words_like_a_shell() {
        let words = |c: &str| split_command(c, "the command").unwrap();
        assert_eq!(
            words("python3 examples/python/smdob.py"),
            ["python3", "examples/python/smdob.py"]
        );
        assert_eq!(
            words(r#"  prog 'a b' "c \"d\" \x" e\ f ''  "#),
            ["prog", "a b", r#"c "d" \x"#, "e f", ""]
        );
        assert!(
            split_command("prog 'open", "the command")
                .unwrap_err()
                .contains("unterminated")
        );
        assert_eq!(
            split_command("   ", "the plant command").unwrap_err(),
            "the plant command is empty"
        );
    }

    #[test]
    fn labels_and_counterparts_come_from_the_script_name() {
        let words = split_command("python3 examples/python/smdob.py", "it").unwrap();
        assert_eq!(label(&words), "smdob.py");
        assert_eq!(builtin_counterpart("smdob.py"), Some("smdob"));
        assert_eq!(
            builtin_counterpart("smdob_implicit.py"),
            Some("smdob-implicit")
        );
        assert_eq!(builtin_counterpart("mine.py"), None);
    }

    #[test]
    fn programs_are_found_on_the_path_or_refused() {
        assert!(find_program("sh", "it").is_ok());
        assert!(
            find_program("no-such-program-here", "it")
                .unwrap_err()
                .contains("not found on PATH")
        );
        assert!(
            find_program("./no/such/file", "it")
                .unwrap_err()
                .contains("not an executable")
        );
    }

    #[test]
    fn shell_assignments_quote_what_needs_it() {
        let env = vec![
            ("A".to_string(), "plain/path-1.toml".to_string()),
            ("B".to_string(), "it's here".to_string()),
        ];
        assert_eq!(
            shell_assignments(&env),
            r"A=plain/path-1.toml B='it'\''s here'"
        );
    }
}
