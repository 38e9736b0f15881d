#!/usr/bin/env bash
# Builds the libFuzzer targets of tests/fuzz (clang-14, -fsanitize=fuzzer,address,undefined) and
# runs each for a bounded time, one after another (docs/fuzzing.md).
#
#   bash host/scripts/run_fuzzers.sh [SECONDS_PER_TARGET] [BUILD_DIR]
#
# SECONDS_PER_TARGET defaults to 60, BUILD_DIR to build-fuzz/. Set FUZZ_TARGETS="fuzz_den fuzz_raw"
# to run a subset. Each target starts from a copy of its seeds (tests/fuzz/corpus/<target>/) in
# out/fuzz/<target>/corpus/, so the checked-in corpus is never rewritten; crashes, leaks, timeouts
# and out-of-memory inputs go to out/fuzz/<target>/, libFuzzer's log to out/fuzz/<target>/log.txt.
# Exits 1 if any target found something (or failed to run), 0 otherwise.
set -euo pipefail

seconds="${1:-60}"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
build="${2:-$root/build-fuzz}"
out="$root/out/fuzz"
targets=(${FUZZ_TARGETS:-fuzz_scene fuzz_nifti fuzz_den fuzz_raw fuzz_tiff})

# clang-14 and its sanitizer/libFuzzer runtimes; the normal build's packages come from setup.sh.
if ! command -v clang++-14 >/dev/null || ! dpkg-query -W -f='${Status}' libclang-rt-14-dev 2>/dev/null | grep -q "install ok installed"; then
  echo "run_fuzzers: installing clang-14 libclang-rt-14-dev"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends clang-14 libclang-rt-14-dev
fi

cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++-14 \
  -DERCUBE_FUZZ=ON -DERCUBE_BUILD_BENCH=OFF >/dev/null
cmake --build "$build" -j "${FUZZ_JOBS:-2}" --target "${targets[@]}"

status=0
for t in "${targets[@]}"; do
  dir="$out/$t"
  mkdir -p "$dir/corpus"
  cp -n "$root/tests/fuzz/corpus/$t/"* "$dir/corpus/" 2>/dev/null || true
  dict=()
  [ -f "$root/tests/fuzz/$t.dict" ] && dict=(-dict="$root/tests/fuzz/$t.dict")
  echo "run_fuzzers: $t for ${seconds}s -> $dir"
  touch "$dir/.started"  # artifacts of earlier runs do not count
  rc=0
  "$build/tests/fuzz/$t" "$dir/corpus" "${dict[@]}" -max_total_time="$seconds" -rss_limit_mb=2048 \
    -malloc_limit_mb=2048 -timeout=10 -print_final_stats=1 -artifact_prefix="$dir/" \
    >"$dir/log.txt" 2>&1 || rc=$?
  grep -E "^(#[0-9]+ +DONE|Done|stat::number_of_executed_units|stat::peak_rss_mb)" "$dir/log.txt" | sed "s/^/  $t: /" || true
  found=$(find "$dir" -maxdepth 1 -type f -newer "$dir/.started" \( -name 'crash-*' -o -name 'leak-*' -o -name 'timeout-*' -o -name 'oom-*' -o -name 'slow-unit-*' \) | wc -l)
  if ((rc != 0 || found != 0)); then
    echo "run_fuzzers: $t FOUND SOMETHING (exit $rc, $found artifact(s) in $dir); see $dir/log.txt"
    grep -m3 -E "ERROR|SUMMARY|runtime error" "$dir/log.txt" | sed "s/^/  $t: /" || true
    status=1
  fi
done
exit $status
