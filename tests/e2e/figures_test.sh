#!/usr/bin/env bash
# scripts/figures.py on the real quick-demo table and its fit: every figure is written as a PNG
# and a PDF that are what they say, and a table without the moduli columns is refused.
set -euo pipefail
gs=$1 src=$2
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
"$gs" fit "$src/tests/data/fit/quick_n512_real.csv" --json > "$out/fits.json"
/usr/bin/python3 "$src/scripts/figures.py" "$src/tests/data/fit/quick_n512_real.csv" \
  --fits "$out/fits.json" --out "$out/figs" > "$out/list"
fail=0
for kind in moduli collapse g-res; do
  for ext in png pdf; do
    f="$out/figs/mu=1-omega=0.001-N=512-$kind.$ext"
    if [[ ! -s "$f" ]] || ! grep -qxF "$f" "$out/list"; then
      echo "FAIL: $f missing or not listed"; fail=1; continue
    fi
    magic=$(head -c 4 "$f" | od -An -c | tr -d ' ')
    case "$ext" in
      png) [[ "$magic" == '211PNG' ]] || { echo "FAIL: $f is not a PNG ($magic)"; fail=1; } ;;
      pdf) [[ "$magic" == '%PDF' ]] || { echo "FAIL: $f is not a PDF ($magic)"; fail=1; } ;;
    esac
    (( $(stat -c %s "$f") > 10000 )) || { echo "FAIL: $f is nearly empty"; fail=1; }
  done
done
[[ $(wc -l < "$out/list") == 6 ]] || { echo "FAIL: expected 6 files"; cat "$out/list"; fail=1; }
printf 'pressure_hat,gamma0_eff\n1e-3,1e-4\n' > "$out/bad.csv"
if /usr/bin/python3 "$src/scripts/figures.py" "$out/bad.csv" --out "$out/bad" 2> "$out/err"; then
  echo "FAIL: a table without moduli columns was accepted"; fail=1
elif ! grep -q "missing column(s) storage_modulus, loss_modulus" "$out/err"; then
  echo "FAIL: unclear refusal: $(cat "$out/err")"; fail=1
fi
exit $fail
