#!/usr/bin/env bash
# The test command: installs what is missing (once per machine), then runs the formatting and lint
# gates and every test of the workspace. Idempotent; quick when already set up and built.
set -euo pipefail
cd "$(dirname "$0")/.."
# The router-mode test needs a stock zenohd, which the set-up installs once per machine (about
# 12 minutes of build); `SWARMBRIDGE_WITH_ZENOHD=0 scripts/test.sh` skips both, and that one test
# says it is skipped.
export SWARMBRIDGE_WITH_ZENOHD="${SWARMBRIDGE_WITH_ZENOHD:-1}"
. scripts/setup.sh

# A build from nothing takes 2.3 GB (docs/RESULTS.md, "The test build's size"); when less than
# twice that is free, say so first rather than fail later with "No space left on device".
target_dir="${CARGO_TARGET_DIR:-target}"
mkdir -p "$target_dir"
free_kb=$(df -Pk "$target_dir" | awk 'NR == 2 { print $4 }')
if [ "${free_kb:-0}" -lt $((5 * 1024 * 1024)) ]; then
  echo "test: warning: only $((free_kb / 1024)) MB free under $target_dir; a build from nothing takes about 2.3 GB" >&2
fi

echo "== cargo fmt --check" >&2
cargo fmt --all -- --check
echo "== cargo clippy (all targets, warnings are errors)" >&2
cargo clippy --workspace --all-targets --locked -- -D warnings
# The end-to-end tests spawn the workspace's binaries from the target directory; `cargo test` builds
# only the binaries of the package under test, so build every one first. With --all-targets the
# binaries get the same features as the tests, so `cargo test` reuses this build.
echo "== cargo build (the binaries the end-to-end tests spawn, and the tests)" >&2
cargo build --workspace --all-targets --locked
echo "== cargo test" >&2
cargo test --workspace --locked
