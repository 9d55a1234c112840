#!/usr/bin/env python3
"""One campaign's collapse fitted again over other windows of cycles and read-offs, as a table.

  window_table.py DATA_DIR SETTING... [--grainsweep BIN] [--seeds 1,2] [--variants]

A SETTING is DISCARD+AVERAGE, optionally followed by :h1 (G'' from the first harmonic of each
cycle instead of the seed's sigma~ at strain zero) and :h1h1 (G' too), e.g. 3+3 3+9 6+6 3+9:h1.
Each row re-reads every job's per-cycle moduli from its job.h5 with rewindow.py (checked against
the job's own per-cycle values), fits the table with `grainsweep fit --json`, and prints beta',
beta'' (error, the systematic spread of its window variants, S_min), G'_res = G'_mu + a P^1/2,
the mean G'' peak height over G'_res and the points used. --variants lists beta'' for each
window variant under its row.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))


def fitted(args, discard, average, loss, storage):
    cmd = [sys.executable, os.path.join(HERE, "rewindow.py"), args.data_dir, "--discard",
           str(discard), "--average", str(average), "--loss", loss, "--storage", storage]
    if args.seeds:
        cmd += ["--seeds", args.seeds]
    table = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    with tempfile.NamedTemporaryFile("w", suffix=".csv", delete=False) as f:
        f.write(table)
    try:
        # Exit 4: no group could be fitted; its JSON says why, and the table shows a dash.
        ran = subprocess.run([args.grainsweep, "fit", f.name, "--json"], capture_output=True,
                             text=True)
        if ran.returncode not in (0, 4):
            sys.exit(f"grainsweep fit failed ({ran.returncode}): {ran.stderr}")
        out = ran.stdout
    finally:
        os.unlink(f.name)
    groups = json.loads(out)
    if len(groups) != 1:
        sys.exit(f"{args.data_dir}: {len(groups)} fit groups; one campaign group expected")
    return groups[0]


def num(x, digits=3):
    return "—" if x is None else f"{x:.{digits}g}"


def pm(obj, digits=3):
    if not obj or obj.get("value") is None:
        return "—"
    return f"{num(obj['value'], digits)} ± {num(obj.get('error'), 2)}"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("data_dir")
    ap.add_argument("settings", nargs="+")
    ap.add_argument("--grainsweep", default="grainsweep")
    ap.add_argument("--seeds", default="")
    ap.add_argument("--variants", action="store_true")
    args = ap.parse_args()
    print("| cycles (discard + average), read-off | β′ (S_min) | β″ (S_min) | β″ window spread "
          "| G′_μ | a | G″ peak / G′_res | points |")
    print("|---|---|---|---|---|---|---|---|")
    for setting in args.settings:
        window, _, readoff = setting.partition(":")
        discard, _, average = window.partition("+")
        loss = "h1" if readoff.startswith("h1") else "seed"
        storage = "h1" if readoff == "h1h1" else "seed"
        g = fitted(args, int(discard), int(average), loss, storage)
        b1, b2, gres = g["beta_prime"], g["beta_double_prime"], g["g_res"]
        peak = (g.get("loss_peak") or {}).get("height_over_g_res")
        label = f"{discard} + {average}" + {"seed": ", seed", "h1": ", G″ first harmonic"}[loss]
        if storage == "h1":
            label += ", G′ first harmonic"
        print(f"| {label} | {pm(b1)} ({num(b1.get('quality'), 2)}) | {pm(b2)} "
              f"({num(b2.get('quality'), 2)}) | {num(b2.get('systematic_error'), 2)} | "
              f"{pm(gres.get('offset'))} | {pm(gres.get('sqrt_coeff'))} | {pm(peak, 2)} | "
              f"{g['points']} |", flush=True)
        if args.variants:
            for v in b2.get("variants") or []:
                print(f"|  β″ {v['window']} | | {num(v.get('value'))} | | | | | |")


if __name__ == "__main__":
    main()
