#!/usr/bin/env bash
# Installs what swarmbridge needs on a fresh machine, once per machine, outside the checkout.
# Idempotent: a second run only checks stamps. Source it (`. scripts/setup.sh`) to get the
# environment (LIBTORCH, LD_LIBRARY_PATH) in the calling shell; run it to just install.
#
# libtorch 2.15.0 (the version tch 0.27 is built against) comes from the PyPI `torch` wheel.
# That wheel is built for CUDA: its libtorch_cpu.so needs libcudart and libcupti at load time and
# its libtorch.so needs libtorch_cuda.so (520 MB, which in turn needs all of CUDA). We keep the CPU
# libraries, take the two small CUDA runtime libraries from NVIDIA's PyPI wheels (they load fine
# without a GPU), and drop libtorch.so's dependency on libtorch_cuda.so with patchelf.
set -euo pipefail

SWARMBRIDGE_CACHE="${SWARMBRIDGE_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/swarmbridge}"
TORCH_VERSION=2.15.0
CUDA_LIBS_VERSION=13.2.86
export LIBTORCH="$SWARMBRIDGE_CACHE/libtorch-$TORCH_VERSION"

_sb_log() { printf 'setup: %s\n' "$*" >&2; }

_sb_install_libtorch() {
  local stamp="$LIBTORCH/.complete"
  [ -f "$stamp" ] && return 0
  command -v python3 >/dev/null || { _sb_log "python3 is required to fetch libtorch"; return 1; }
  _sb_log "installing libtorch $TORCH_VERSION into $LIBTORCH (once per machine)"
  local dl="$SWARMBRIDGE_CACHE/downloads"
  mkdir -p "$dl"
  python3 -m pip download --quiet --no-deps --only-binary=:all: -d "$dl" \
    "torch==$TORCH_VERSION" \
    "nvidia-cuda-runtime==$CUDA_LIBS_VERSION.*" "nvidia-cuda-cupti==$CUDA_LIBS_VERSION.*" "patchelf"
  local tmp="$LIBTORCH.partial"
  rm -rf "$tmp" && mkdir -p "$tmp"
  python3 - "$dl" "$tmp" "$TORCH_VERSION" <<'PY'
import glob, os, shutil, sys, zipfile
dl, out, version = sys.argv[1:]
keep_libs = {"libc10.so", "libtorch.so", "libtorch_cpu.so", "libgomp.so.1", "libshm.so"}
wheel = glob.glob(os.path.join(dl, f"torch-{version}-*.whl"))[0]
with zipfile.ZipFile(wheel) as z:
    for info in z.infolist():
        name = info.filename
        if name.startswith("torch/include/") and not name.endswith("/"):
            rel = name[len("torch/"):]
        elif name.startswith("torch/lib/") and os.path.basename(name) in keep_libs:
            rel = "lib/" + os.path.basename(name)
        else:
            continue
        dest = os.path.join(out, rel)
        os.makedirs(os.path.dirname(dest), exist_ok=True)
        with z.open(info) as src, open(dest, "wb") as dst:
            shutil.copyfileobj(src, dst)
for pattern, lib in (("nvidia_cuda_runtime-*.whl", "libcudart.so.13"),
                     ("nvidia_cuda_cupti-*.whl", "libcupti.so.13"),
                     ("patchelf-*.whl", "patchelf")):
    with zipfile.ZipFile(glob.glob(os.path.join(dl, pattern))[0]) as z:
        member = next(n for n in z.namelist() if os.path.basename(n) == lib)
        dest = os.path.join(out, "bin" if lib == "patchelf" else "lib", lib)
        os.makedirs(os.path.dirname(dest), exist_ok=True)
        with z.open(member) as src, open(dest, "wb") as dst:
            shutil.copyfileobj(src, dst)
os.chmod(os.path.join(out, "bin", "patchelf"), 0o755)
with open(os.path.join(out, "build-version"), "w") as f:
    f.write(version + "\n")
PY
  "$tmp/bin/patchelf" --remove-needed libtorch_cuda.so "$tmp/lib/libtorch.so"
  rm -rf "$LIBTORCH" && mv "$tmp" "$LIBTORCH"
  touch "$stamp"
  rm -rf "$dl"
  _sb_log "libtorch ready"
}

# >>> tensorboard: the Python reader the dashboard's event-file test checks against
# The dashboard writes TensorBoard event files by hand, so its test reads them back with
# TensorBoard's own reader: that proves what TensorBoard will show, not what our encoder believes.
# A venv keeps it apart from the machine's Python; where the venv module is missing (Debian without
# python3-venv), a `pip install --target` and a wrapper that sets PYTHONPATH do the same job.
TENSORBOARD_VERSION=2.22.0
_sb_install_tensorboard() {
  local dir="$SWARMBRIDGE_CACHE/python-tensorboard"
  local stamp="$dir/.complete-$TENSORBOARD_VERSION"
  [ -f "$stamp" ] && return 0
  command -v python3 >/dev/null || { _sb_log "python3 is required for the TensorBoard reader"; return 1; }
  _sb_log "installing tensorboard $TENSORBOARD_VERSION into $dir (once per machine)"
  rm -rf "$dir"
  if python3 -m venv "$dir" >/dev/null 2>&1; then
    "$dir/bin/python" -m pip install --quiet --disable-pip-version-check \
      "tensorboard==$TENSORBOARD_VERSION"
  else
    rm -rf "$dir"
    python3 -m pip install --quiet --disable-pip-version-check --root-user-action=ignore --target "$dir/site-packages" \
      "tensorboard==$TENSORBOARD_VERSION"
    mkdir -p "$dir/bin"
    printf '#!/bin/sh\nPYTHONPATH="%s${PYTHONPATH:+:$PYTHONPATH}" exec "%s" "$@"\n' \
      "$dir/site-packages" "$(command -v python3)" >"$dir/bin/python"
    chmod +x "$dir/bin/python"
  fi
  touch "$stamp"
  _sb_log "tensorboard ready"
}
# <<< tensorboard

# >>> zenohd: the stock Zenoh router the router-mode tests run every process through
# From crates.io, as Zenoh users install it, into the cache; only when the caller asks
# (SWARMBRIDGE_WITH_ZENOHD=1, which the test command sets): the main job needs no router.
ZENOHD_VERSION=1.10.2
_sb_install_zenohd() {
  local dir="$SWARMBRIDGE_CACHE/zenohd-$ZENOHD_VERSION"
  [ -f "$dir/.complete" ] && return 0
  _sb_log "installing zenohd $ZENOHD_VERSION into $dir (once per machine; a few minutes)"
  rm -rf "$dir.partial"
  cargo install zenohd --version "$ZENOHD_VERSION" --locked --quiet --root "$dir.partial"
  rm -rf "$dir" && mv "$dir.partial" "$dir"
  touch "$dir/.complete"
  _sb_log "zenohd ready"
}
# <<< zenohd
# >>> foxglove: the Python readers the viz tests check MCAP files and the live view with
# Independent implementations, not our own idea of the formats: the `mcap` package and its protobuf
# decoder read the MCAP files, `websockets` speaks Foxglove's protocol to the live server. They go
# into the TensorBoard environment, so that one SWARMBRIDGE_PYTHON runs every reader.
MCAP_VERSION=1.6.0
MCAP_PROTOBUF_VERSION=0.6.0
WEBSOCKETS_VERSION=17.4
_sb_install_foxglove_readers() {
  local dir="$SWARMBRIDGE_CACHE/python-tensorboard"
  local stamp="$dir/.complete-foxglove-$MCAP_VERSION-$MCAP_PROTOBUF_VERSION-$WEBSOCKETS_VERSION"
  [ -f "$stamp" ] && return 0
  local packages=("mcap==$MCAP_VERSION" "mcap-protobuf-support==$MCAP_PROTOBUF_VERSION" "websockets==$WEBSOCKETS_VERSION")
  _sb_log "installing ${packages[*]} into $dir (once per machine)"
  if [ -d "$dir/site-packages" ]; then
    python3 -m pip install --quiet --disable-pip-version-check --root-user-action=ignore --target "$dir/site-packages" \
      "${packages[@]}"
  else
    "$dir/bin/python" -m pip install --quiet --disable-pip-version-check "${packages[@]}"
  fi
  touch "$stamp"
  _sb_log "foxglove readers ready"
}
# <<< foxglove

_sb_check_toolchain() {
  command -v cargo >/dev/null || { _sb_log "cargo not found: install the Rust toolchain (rustup)"; return 1; }
  # The test command runs rustfmt and clippy; say so plainly rather than fail mid-way.
  for component in fmt clippy; do
    cargo "$component" --version >/dev/null 2>&1 || {
      _sb_log "cargo $component not found: rustup component add ${component/fmt/rustfmt}"
      return 1
    }
  done
}

_sb_check_toolchain
_sb_install_libtorch
_sb_install_tensorboard  # tensorboard
_sb_install_foxglove_readers  # foxglove
export SWARMBRIDGE_PYTHON="$SWARMBRIDGE_CACHE/python-tensorboard/bin/python"  # tensorboard
if [ "${SWARMBRIDGE_WITH_ZENOHD:-0}" = 1 ]; then  # zenohd
  _sb_install_zenohd
  export SWARMBRIDGE_ZENOHD="$SWARMBRIDGE_CACHE/zenohd-$ZENOHD_VERSION/bin/zenohd"
fi
export LD_LIBRARY_PATH="$LIBTORCH/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
