#!/usr/bin/env bash
# Coverage-guided fuzzing of the particle-file readers (bgeo, vtk, vtu) and the scene parser with
# libFuzzer through cargo-fuzz, on the stable toolchain: `--sanitizer none` needs no nightly
# flag (cargo-fuzz then adds only stable `-C` options: the sancov coverage passes). Safe Rust
# needs no AddressSanitizer; what counts as a crash is a panic, an abort (Rust aborts on a
# refused allocation), a run over 5 s, more than 2 GiB resident, or a broken promise of
# crates/metasurf-core/tests/promises/mod.rs.
#
#   bash scripts/fuzz.sh [SECONDS_PER_TARGET=600] [TARGETS="bgeo vtk vtu scene"]
#
# The targets run one after another on one core; run two of these with different targets to use
# two.
#
# Needs `cargo install cargo-fuzz` and a C++ compiler (libFuzzer is built from source by the
# libfuzzer-sys crate). The starting corpora are the seeds of the mutation test (the repository's
# sample files and small hand-made ones), written by `HOSTILE_DUMP_SEEDS`; the grown corpora stay
# in fuzz/corpus/<target>, crashes in fuzz/artifacts/<target>/ (both ignored by git). Each
# target's figures go to fuzz/summary-<target>.txt: runs, coverage, corpus size and crashes.
set -euo pipefail
seconds=${1:-600}
targets=${2:-bgeo vtk vtu scene}
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
HOSTILE_DUMP_SEEDS="$root/fuzz/corpus" cargo test -q --release -p metasurf-core --test hostile \
  > /dev/null
cd fuzz
cargo fuzz build -s none -O
for t in $targets; do
  mkdir -p "artifacts/$t"
  log="fuzz-$t.log"
  start=$(date -u +%FT%TZ)
  set +e
  cargo fuzz run -s none -O "$t" "corpus/$t" -- -max_total_time="$seconds" -timeout=5 \
    -rss_limit_mb=2048 -malloc_limit_mb=2048 -print_final_stats=1 > "$log" 2>&1
  rc=$?
  set -e
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | awk '{s += $2} END {print s + 0}')
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | awk '{print $2}')
  crashes=$(find "artifacts/$t" -type f | wc -l)
  echo "$t start=$start seconds=$seconds rc=$rc runs=$runs cov=${cov:-?} corpus=$(ls "corpus/$t" | wc -l) crashes=$crashes" \
    | tee "summary-$t.txt"
done
