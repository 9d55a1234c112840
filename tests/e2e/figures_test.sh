#!/usr/bin/env bash
# scripts/figures.py on the real quick-demo table and its fit: figures_check.py compares what
# each figure drew (the JSON beside it) with the table and the fit; then the same without a fit,
# a table without the moduli columns, an interpreter without matplotlib (the clear message) and
# one earlier on the PATH (the script runs /usr/bin/python3 instead).
set -euo pipefail
gs=$1 src=$2
script=$src/scripts/figures.py check=$src/tests/e2e/figures_check.py
table=$src/tests/data/fit/quick_n512_real.csv
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
fail=0
"$gs" fit "$table" --json > "$out/fits.json"

/usr/bin/python3 "$script" "$table" --fits "$out/fits.json" --out "$out/figs" > "$out/list"
/usr/bin/python3 "$check" "$table" "$out/fits.json" "$out/figs" "$out/list" || fail=1

/usr/bin/python3 "$script" "$table" --out "$out/nofit" --format png > "$out/list-nofit"
/usr/bin/python3 "$check" "$table" - "$out/nofit" "$out/list-nofit" png || fail=1

printf 'pressure_hat,gamma0_eff\n1e-3,1e-4\n' > "$out/bad.csv"
if /usr/bin/python3 "$script" "$out/bad.csv" --out "$out/bad" 2> "$out/err"; then
  echo "FAIL: a table without moduli columns was accepted"; fail=1
elif ! grep -q "missing column(s) storage_modulus, loss_modulus" "$out/err"; then
  echo "FAIL: unclear refusal: $(cat "$out/err")"; fail=1
fi

# /usr/bin/python3 -S has no dist-packages: as a system without python3-matplotlib.
if /usr/bin/python3 -S "$script" "$table" --out "$out/none" 2> "$out/err"; then
  echo "FAIL: drew figures without matplotlib"; fail=1
elif ! grep -qF "figures needs python3-matplotlib: apt-get install python3-matplotlib" "$out/err" \
    || grep -q Traceback "$out/err"; then
  echo "FAIL: unclear message without matplotlib: $(cat "$out/err")"; fail=1
fi

# Another python3 without matplotlib (as pyenv's, first on the PATH): /usr/bin/python3 draws.
mkdir "$out/bin" && ln -s /usr/bin/python3 "$out/bin/python3"
if ! PATH="$out/bin:$PATH" python3 -S "$script" "$table" --out "$out/other" --format svg \
    > "$out/list-other" 2> "$out/err"; then
  echo "FAIL: figures.py under another python3: $(cat "$out/err")"; fail=1
elif ! grep -qF "running /usr/bin/python3" "$out/err" \
    || [[ $(grep -c '\.svg$' "$out/list-other") != 5 ]]; then
  echo "FAIL: not redrawn by /usr/bin/python3: $(cat "$out/err" "$out/list-other")"; fail=1
fi
if GS_FIGURES_NO_REEXEC=1 "$out/bin/python3" -S "$script" "$table" --out "$out/kept" \
    2> "$out/err" || ! grep -qF "figures needs python3-matplotlib" "$out/err"; then
  echo "FAIL: GS_FIGURES_NO_REEXEC did not keep the interpreter: $(cat "$out/err")"; fail=1
fi
[[ $fail == 0 ]] && echo "figures: all checks passed"
exit $fail
