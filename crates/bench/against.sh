#!/usr/bin/env bash
# The bench's headline rows of this tree against another revision's, in one session:
# the lockstep rate (three processes, 400 000 cycles) and the 1 kHz real-time latency
# p50, run as pairs that alternate which tree goes first, so a host that drifts over the
# session moves both sides alike.
#
#   crates/bench/against.sh REV [--pairs N] [--out DIR]
#
# REV is any git revision; it is checked out in target/against/<hash> and built there
# once. Writes against.json and prints a table of the medians. Run nothing else
# real-time beside it.
set -euo pipefail
cd "$(dirname "$0")/../.."

usage() { echo "usage: crates/bench/against.sh REV [--pairs N] [--out DIR]" >&2; exit 2; }
[ $# -ge 1 ] || usage
rev=$1
shift
pairs=5
out=runs/against-$(date +%Y%m%d-%H%M%S)
while [ $# -gt 0 ]; do
    case "$1" in
        --pairs) pairs=${2:?--pairs needs a count}; shift 2 ;;
        --out) out=${2:?--out needs a directory}; shift 2 ;;
        *) echo "against.sh: unknown argument $1" >&2; usage ;;
    esac
done
case "$pairs" in
    '' | *[!0-9]* | 0) echo "against.sh: --pairs must be a positive whole number, not $pairs" >&2; exit 2 ;;
esac
hash=$(git rev-parse --verify --quiet "$rev^{commit}") \
    || { echo "against.sh: $rev is not a revision of this repository" >&2; exit 2; }
command -v python3 >/dev/null || { echo "against.sh: python3 is needed for the table" >&2; exit 1; }

tree=target/against/${hash:0:12}
if [ ! -d "$tree" ]; then
    git worktree add --detach "$tree" "$hash" >/dev/null
fi
echo "against.sh: building $rev (${hash:0:12}) in $tree and this tree" >&2
(cd "$tree" && cargo build --release --quiet --bins)
cargo build --release --quiet --workspace --bins
mkdir -p "$out"
old_bin=$tree/target/release/hil
new_bin=target/release/hil

# One pair of runs of `kind` for pair `i`, the old tree first on odd pairs.
run_one() {
    local side=$1 kind=$2 i=$3 bin
    [ "$side" = old ] && bin=$old_bin || bin=$new_bin
    local dir=$out/$side-$kind-$i
    case "$kind" in
        lockstep) args=(--mode lockstep --duration 400) ;;
        # The brake is not what is measured: a host pause must not end the run early.
        realtime) args=(--mode realtime --rate 1000 --duration 20 --hold-misses 1000000) ;;
    esac
    "$bin" run --quiet --out "$dir" --run-id "against-$$-$side-$kind-$i" "${args[@]}" >"$dir.log" 2>&1 \
        || { echo "against.sh: the $side tree's $kind run $i failed; see $dir.log" >&2; exit 1; }
}
for i in $(seq 1 "$pairs"); do
    if [ $((i % 2)) = 1 ]; then order="old new"; else order="new old"; fi
    for kind in lockstep realtime; do
        for side in $order; do
            run_one "$side" "$kind" "$i"
        done
    done
    echo "against.sh: pair $i of $pairs done" >&2
done

python3 - "$out" "$rev" "$hash" "$(git rev-parse HEAD)" "$pairs" <<'EOF'
import json, statistics, sys
out, rev, old_hash, new_hash, pairs = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], int(sys.argv[5])
def timing(side, kind, i):
    with open(f"{out}/{side}-{kind}-{i}/summary.json") as f:
        return json.load(f)["timing"]
rows = {}
for side in ("old", "new"):
    lock = [timing(side, "lockstep", i)["cycles_per_s"] for i in range(1, pairs + 1)]
    rt = [timing(side, "realtime", i) for i in range(1, pairs + 1)]
    rows[side] = {
        "lockstep_cycles_per_s": lock,
        "realtime_1000_p50_us": [t["latency_us"]["p50"] for t in rt],
        "realtime_1000_misses": [t["deadline_misses"] for t in rt],
    }
report = {"old": {"rev": rev, "commit": old_hash}, "new": {"commit": new_hash}, "pairs": pairs,
          "runs": rows,
          "median": {side: {k: statistics.median(v) for k, v in r.items()} for side, r in rows.items()}}
with open(f"{out}/against.json", "w") as f:
    json.dump(report, f, indent=2)
m = report["median"]
print(f"| median of {pairs} pairs | {rev} ({old_hash[:9]}) | this tree ({new_hash[:9]}) | new / old |")
print("|---|---|---|---|")
for key, name in [("lockstep_cycles_per_s", "lockstep, cycles/s"),
                  ("realtime_1000_p50_us", "1 kHz latency p50, us"),
                  ("realtime_1000_misses", "1 kHz deadline misses")]:
    o, n = m["old"][key], m["new"][key]
    ratio = f"{n / o:.2f}" if o else "-"
    print(f"| {name} | {o:.6g} | {n:.6g} | {ratio} |")
print(f"\n{out}/against.json")
EOF
