#!/usr/bin/env bash
# Fine-registration peer comparison on the small_gicp pair (tests/data/real/small_gicp_*), one core,
# one table (see align_peers.py): our GICP and point-to-plane ICP against small_gicp's GICP and Open3D's
# point-to-plane ICP, all at the same 0.25 m voxel, 1 thread, medians of --repeat runs.
#
#   bench/align_peers.sh [--repeat N] [--voxel-m V]
#
# Uses the venv outside the repo ($SITETWIN_BENCH_VENV, default ~/.cache/sitetwin/bench-venv; codec_peers.sh
# makes the same one) with small_gicp, open3d and numpy; open3d needs the Debian package libusb-1.0-0
# (installed with apt-get when missing and possible). Expects `sitetwin` built in release
# ($CARGO_TARGET_DIR/release or target/release) and builds nothing else; pins the run to core 0.
set -euo pipefail
cd "$(dirname "$0")/.."

venv="${SITETWIN_BENCH_VENV:-$HOME/.cache/sitetwin/bench-venv}"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
if ! "$venv/bin/python" -c "import small_gicp, open3d, numpy" 2>/dev/null; then
    if ! ldconfig -p | grep -q libusb-1.0; then
        if [ "$(id -u)" = 0 ]; then apt-get install -y libusb-1.0-0; else sudo apt-get install -y libusb-1.0-0; fi
    fi
    "$venv/bin/pip" install --quiet small_gicp open3d numpy
fi

bin="${CARGO_TARGET_DIR:-target}/release/sitetwin"
if [ ! -x "$bin" ]; then
    echo "build sitetwin first: cargo build --release --locked -p sitetwin (expected at $bin)" >&2
    exit 1
fi

pin=()
if command -v taskset >/dev/null; then
    pin=(taskset -c 0)
fi
export OMP_NUM_THREADS=1
exec "${pin[@]}" "$venv/bin/python" bench/align_peers.py --sitetwin "$bin" "$@"
