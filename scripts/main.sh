#!/usr/bin/env bash
# The main job. Installs what is missing (once per machine), builds the release binaries, and
# evaluates the shipped policies through the full swarm (a world and 3 agents as processes over
# Zenoh, each agent acting greedily with the trained Q-network and running Algorithm 1 peer to
# peer with its neighbours) on the same evaluation episodes, which training never saw, beside the
# slot heuristic and random motion; prints one table with the paper's approach A below:
#   approach-a       pure RL (DESIGN §7's method)             data/checkpoints/approach-a
#   approach-a-curriculum-band-vdn
#                    rewards alone, no prior knowledge: value decomposition and a curriculum over
#                    the targets' separation (the best of five seeds, docs/RESULTS.md)
#   approach-a-demo  learned with the slot heuristic's demonstrations (prior knowledge)
#   slot, random     the references of DESIGN §7
# MAIN_EPISODES sets the episodes per row (default 100; each row takes under a minute here).
# Extra arguments go to `swarmbridge compare` (e.g. --log-dir DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/setup.sh

cargo build --release --locked --workspace --bins
exec "${CARGO_TARGET_DIR:-target}/release/swarmbridge" compare approach-a approach-a-curriculum-band-vdn approach-a-demo slot random \
  --episodes "${MAIN_EPISODES:-100}" "$@"
