#!/usr/bin/env bash
# GPU check: build, run the conservation tests (mechanics, heat, the GPU totals) and the bench at 1M, 8M and 32M particles on
# the machine's GPU, and print one table. A few minutes on a data-centre GPU. Usage: scripts/gpu_check.sh [SIZES]
# (default 1000000,8000000,32000000). SPLAT_ADAPTER=NAME picks the adapter (see docs/architecture.md "Choosing an adapter").
set -euo pipefail
cd "$(dirname "$0")/.."
sizes="${1:-1000000,8000000,32000000}"
cargo build --release
echo "== conservation tests (mechanics, heat, GPU totals vs host) on the default adapter"
cargo test --release --test mechanics --test thermal --test totals -- --test-threads 1 2>&1 | grep -E "^test |test result" || true
echo "== bench at ${sizes} particles"
./target/release/splat bench --sizes "${sizes}" --repeats 3 --json bench_gpu.json
echo "== wrote bench_gpu.json"
