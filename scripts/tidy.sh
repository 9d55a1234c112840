#!/usr/bin/env bash
# clang-format over every C++ file, then clang-tidy over the project's own code (base/, engine/, scheduler/; not tests/), with the
# checks of .clang-tidy as errors. Uses the release build's compile_commands.json (run
# scripts/test.sh or `cmake --preset release` first).
#   scripts/tidy.sh            every source file
#   scripts/tidy.sh FILE...    only these
set -euo pipefail
cd "$(dirname "$0")/.."
db=build/release
if [[ ! -f "$db/compile_commands.json" ]]; then
  echo "tidy.sh: no $db/compile_commands.json: run cmake --preset release first" >&2
  exit 2
fi
# The generated sources (embedded web page and migrations) are data, not code to lint.
if (($#)); then
  files=("$@")
else
  mapfile -t files < <(git ls-files 'base/*.cpp' 'engine/*.cpp' 'scheduler/*.cpp')
fi
# Layout first (cheap): every C++ file of the repository, tests included, as .clang-format says.
mapfile -t all_cpp < <(git ls-files '*.cpp' '*.h')
if ! clang-format-14 --dry-run --Werror "${all_cpp[@]}" 2>/dev/null; then
  clang-format-14 --dry-run "${all_cpp[@]}" 2>&1 | grep -E "^[^ ].*: warning:" | cut -d: -f1 | sort -u
  echo "tidy: the files above differ from .clang-format (clang-format-14 -i FILE)" >&2
  exit 1
fi
log=$(mktemp)
trap 'rm -f "$log"' EXIT
# -Wthread-safety: clang checks the lock annotations (GS_GUARDED_BY, ...) of every file here,
# which the GCC release build cannot.
if run-clang-tidy-14 -p "$db" -extra-arg=-Wthread-safety -j "$(nproc 2>/dev/null || echo 2)" -quiet "${files[@]/#/$PWD/}" >"$log" 2>&1; then
  echo "tidy: ${#files[@]} files clean"
else
  grep -E "(warning|error):" "$log" | sed 's/\x1b\[[0-9;]*m//g' | sort -u
  echo "tidy: findings above (checks in .clang-tidy)" >&2
  exit 1
fi
