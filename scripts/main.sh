#!/usr/bin/env bash
# The main job. Installs what is missing (once per machine), builds the release binaries, and
# evaluates the shipped approach-a checkpoint (data/checkpoints/approach-a) through the full swarm: a
# world and 3 agents as processes over Zenoh, each agent acting greedily with the trained
# Q-network and running Algorithm 1 peer to peer with its neighbours, on 100 episodes training
# never saw. Prints per-episode lines and the paper's table row.
# Extra arguments go to `swarmbridge eval` (e.g. --episodes 20, --json out.json).
# SWARMBRIDGE_POLICY names another shipped policy (data/experiments/NAME.toml with data/checkpoints/NAME):
# approach-a-vdn, or approach-a-demo (learned with the slot heuristic's demonstrations).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/setup.sh

cargo build --release --locked --workspace --bins
policy="${SWARMBRIDGE_POLICY:-approach-a}"
if [[ ! -f "data/experiments/$policy.toml" || ! -d "data/checkpoints/$policy" ]]; then
  echo "no shipped policy '$policy' (need data/experiments/$policy.toml and data/checkpoints/$policy)" >&2
  exit 2
fi
exec target/release/swarmbridge eval --experiment "data/experiments/$policy.toml" \
  --checkpoint "data/checkpoints/$policy" "$@"
