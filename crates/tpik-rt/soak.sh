#!/usr/bin/env bash
# The loopback soak of tpik-rt: the loop at 1 kHz against a closed-loop kinematic TRIDENT
# client at 1 kHz on 127.0.0.1 for SECONDS (default 600), then its figures (cycle
# p50/p99/max, overruns, round trip, resident memory, allocations) and one JSON line.
# Exits 1 if a check fails: an allocation after start-up, memory growth, a rejected state,
# a controller error, a state not answered, and overruns beyond the 1 % that the p99 leaves.
#
#   crates/tpik-rt/soak.sh [SECONDS] [more flags of examples/soak.rs]
#
# The timing check (overruns, cycle p99 within the period) is for a quiet or real-time
# machine: on a shared one other processes decide it. `--no-timing-bounds` (what CI passes,
# scripts/test) reports the timing without failing on it; every other check stays. By hand,
# without the flag, the timing is checked.
#
# As root the loop's thread runs under SCHED_FIFO 50 with its pages locked, as a
# deployment would (TPIK_RT_SOAK_PRIORITY=0 runs it as an ordinary thread instead).
set -euo pipefail
cd "$(dirname "$0")/../.."

seconds="${1:-600}"
shift || true
priority="${TPIK_RT_SOAK_PRIORITY:-50}"
flags=()
if [ "$(id -u)" = 0 ] && [ "$priority" != 0 ]; then
    flags+=(--realtime-priority "$priority")
fi

# the workspace's examples with its features (as cargo test --workspace builds them: nothing
# to recompile after it; -p tpik-rt alone would resolve other features)
cargo build --release --quiet --workspace --examples
exec target/release/examples/soak --duration "$seconds" "${flags[@]}" "$@"
