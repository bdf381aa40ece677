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
#   ./launch.sh --help               all commands; ./launch.sh run --help for run options
# Relative paths in options are relative to the repository (the script runs from there).
set -euo pipefail
cd "$(dirname "$0")"

if ! command -v cargo >/dev/null 2>&1; then
    echo "launch.sh: cargo is not installed; install a stable Rust toolchain first" >&2
    exit 1
fi
cargo build --release --quiet --workspace --bins

case "${1:-}" in
    run | compare | bench | soak | help | -h | --help | -V | --version) ;;
    *) set -- run "$@" ;;
esac
# exec: Ctrl-C reaches hil and its children directly; hil stops and reaps them.
exec target/release/hil "$@"
