#!/usr/bin/env bash
# The one entry point: builds in release mode if needed, then runs `hil`.
#
#   ./launch.sh                      the default experiment: two-link SMDOB, real time, 1 kHz,
#                                    across the three processes (monitor, controller, plant)
#   ./launch.sh [run options]        e.g. --scenario scenarios/one_link.toml --controller pd
#                                         --mode lockstep|realtime|offline --rate 2000 --duration 5
#                                         --out DIR --fault kill:controller@2
#   ./launch.sh compare --out DIR    every controller on both paper scenarios, plus a rate sweep
#   ./launch.sh bench [--quick]      latency benchmark on pinned cores
#   ./launch.sh soak --runs 50       repeated random kill/stop faults
#   ./launch.sh --role plant --listen tcp/ADDR:PORT        two hosts: the robot's host
#   ./launch.sh --role controller --connect tcp/ADDR:PORT  two hosts: the controller's host
#   ./launch.sh --controller-cmd "python3 examples/python/smdob.py"
#                                    your own controller process in place of the built-in one
#   ./launch.sh --help               all commands; ./launch.sh run --help for run options
# Relative paths in options are relative to the repository (the script runs from there).
set -euo pipefail
cd "$(dirname "$0")"

if ! command -v cargo >/dev/null 2>&1; then
    echo "launch.sh: cargo is not installed; install a stable Rust toolchain first" >&2
    exit 1
fi
# --lib: the client library (libhil_client.so) that C, C++ and Python controllers use.
cargo build --release --quiet --workspace --bins --lib

# A two-host role needs the zenoh bridge: its own workspace, built the first time a
# role asks for it (a few minutes once; the default run never builds it).
# `bench` as root measures the loop across two network namespaces: it needs it too.
for arg in "$@"; do
    if [ "$arg" = "--role" ] || [ "${arg#--role=}" != "$arg" ] \
        || { [ "${1:-}" = bench ] && [ "$(id -u)" = 0 ]; }; then
        if [ ! -x target/release/hil-bridge ]; then
            echo "launch.sh: building the zenoh bridge for two-host runs (first time only, several minutes)" >&2
        fi
        cargo build --release --quiet --manifest-path crates/bridge/Cargo.toml --target-dir target
        break
    fi
done

# Options alone (or nothing) mean `run`; a first word is a command of hil's own
# (`hil --help` lists them), so new commands need no change here.
case "${1:-}" in
    -h | --help | -V | --version) ;;
    "" | -*) set -- run "$@" ;;
esac
# The repository's Python environment (python/requirements.txt), when it exists, comes
# first on PATH, so `--controller-cmd "python3 examples/python/smdob.py"` finds iceoryx2.
if [ -x .venv/bin/python3 ]; then
    export PATH="$PWD/.venv/bin:$PATH"
fi
# exec: Ctrl-C reaches hil and its children directly; hil stops and reaps them.
exec target/release/hil "$@"
