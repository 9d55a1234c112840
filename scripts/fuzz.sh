#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz, clang-14, ASan+UBSan: preset "fuzz", build/fuzz) and
# runs each one from its seed corpus, one after the other.
#   scripts/fuzz.sh                 60 s per target
#   scripts/fuzz.sh --seconds S     S seconds per target
#   scripts/fuzz.sh --runs N        N inputs per target (as CI does)
#   scripts/fuzz.sh --only NAME     one target (e.g. sweep_spec); options combine
# New inputs go to build/fuzz/corpus/<name>/ (the seeds in tests/fuzz/corpus/ stay as they are);
# a crashing input is saved as build/fuzz/artifacts/<name>-crash-*. Exit status 1 if any failed.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=60
runs=-1
only=""
while (($#)); do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    --runs) runs="$2"; seconds=0; shift 2 ;;
    --only) only="$2"; shift 2 ;;
    *) echo "usage: $0 [--seconds S] [--runs N] [--only NAME]" >&2; exit 2 ;;
  esac
done

launcher=()
if command -v ccache >/dev/null; then
  launcher=(-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
fi
cmake --preset fuzz "${launcher[@]}" >/dev/null
cmake --build --preset fuzz -j "$(nproc 2>/dev/null || echo 2)"

status=0
summary=()
mkdir -p build/fuzz/artifacts
for source in tests/fuzz/*_fuzz.cpp; do
  name=$(basename "$source" _fuzz.cpp)
  if [[ -n "$only" && "$name" != "$only" ]]; then continue; fi
  mkdir -p "build/fuzz/corpus/$name"
  args=(-max_len=8192 -timeout=10 -rss_limit_mb=2048 -print_final_stats=1
        "-artifact_prefix=build/fuzz/artifacts/$name-")
  if [[ -f "tests/fuzz/$name.dict" ]]; then args+=("-dict=tests/fuzz/$name.dict"); fi
  if ((runs >= 0)); then args+=("-runs=$runs"); else args+=("-max_total_time=$seconds"); fi
  log="build/fuzz/$name.log"
  echo "fuzz: $name ${args[*]}"
  if "build/fuzz/tests/fuzz/${name}_fuzz" "${args[@]}" "build/fuzz/corpus/$name" \
      "tests/fuzz/corpus/$name" >"$log" 2>&1; then
    result="ok"
  else
    result="FAILED (see $log)"
    status=1
    tail -n 40 "$log" >&2
  fi
  executions=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || true)
  speed=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' || true)
  summary+=("$name: ${executions:-?} executions, ${speed:-?}/s, $result")
done
printf 'fuzz: %s\n' "${summary[@]}"
exit "$status"
