#!/usr/bin/env bash
# Packages the four binaries with the libtorch libraries they need, as a tarball that runs from any
# directory of another machine of this kind (x86_64 Linux with glibc and libstdc++, as Debian 12):
#
#   swarmbridge/bin/{swarmbridge,sb-world,sb-agent,sb-learner}
#   swarmbridge/lib/   libtorch 2.15.0's CPU libraries and the two CUDA runtime stubs they load
#
# Each binary finds lib/ relative to itself ($ORIGIN/../lib): the absolute path into the builder's
# cache that the build puts on their run path is replaced. The launcher finds the other three next
# to itself, so `swarmbridge/bin/swarmbridge run` works from wherever the tarball is unpacked.
#
# Usage: scripts/package.sh [OUT.tar]   (default dist/swarmbridge-<commit>-linux-x86_64.tar)
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/setup.sh

out="${1:-dist/swarmbridge-$(git describe --always --dirty)-linux-x86_64.tar}"
cargo build --release --locked --workspace --bins

stage=$(mktemp -d)
trap 'rm -rf "$stage"' EXIT
root="$stage/swarmbridge"
mkdir -p "$root/bin" "$root/lib"
bins=(swarmbridge sb-world sb-agent sb-learner)
for b in "${bins[@]}"; do
  cp "${CARGO_TARGET_DIR:-target}/release/$b" "$root/bin/"
done
# Every library of libtorch's folder that a binary loads, directly or not (ldd follows the chain).
for b in "${bins[@]}"; do
  ldd "$root/bin/$b" | awk -v dir="$LIBTORCH/lib/" 'index($3, dir) == 1 { print $3 }'
done | sort -u | while read -r lib; do
  cp "$lib" "$root/lib/"
done
for b in "${bins[@]}"; do
  "$LIBTORCH/bin/patchelf" --set-rpath '$ORIGIN/../lib' "$root/bin/$b"
done
# The libraries find each other by $ORIGIN already (the torch wheel's own run path).
mkdir -p "$(dirname "$out")"
tar -C "$stage" -cf "$out" swarmbridge
echo "package: $out ($(du -h "$out" | cut -f1)): $(ls "$root/lib" | tr '\n' ' ')" >&2
