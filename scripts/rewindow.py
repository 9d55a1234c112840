#!/usr/bin/env python3
"""Moduli of finished jobs re-read over another window of cycles, as a table for `grainsweep fit`.

A job's job.h5 holds sigma_xy at samples_per_cycle phases over every cycle, the discarded ones
included. This reads the seed's G', G'' (the waveform read-off of engine/include/dem/moduli.h) and
the first-harmonic G'_1, G''_1 of each cycle, checks them against the job's own per-cycle values
where the job averaged (to 1e-9 relative: the same formulas, summed in another order), and writes one row per job with
the means and standard errors over cycles [discard, discard + average).

  rewindow.py DATA_DIR --discard D --average A [--loss h1] > table.csv
  grainsweep fit table.csv

--loss h1 puts the first-harmonic G''_1 in the loss_modulus column (and G'_1 in the storage
one with --storage h1), to compare the read-offs in the same fit.
"""
import argparse
import glob
import math
import os
import sys

import h5py
import numpy as np


def cycle_moduli(sigma, gamma0):
    s = len(sigma)
    tilde = sigma - sigma.mean()
    storage = tilde[s // 4] / gamma0
    loss = max(tilde[0], tilde[s // 2]) / gamma0
    k = np.arange(s)
    phase = 2 * np.pi * k / s
    storage_h1 = 2 * np.dot(sigma, np.sin(phase)) / s / gamma0
    loss_h1 = 2 * np.dot(sigma, np.cos(phase)) / s / gamma0
    return storage, loss, storage_h1, loss_h1


def mean_err(values):
    v = np.asarray(values, dtype=float)
    if len(v) < 2:
        return float(v.mean()), 0.0
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(len(v)))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("data_dir")
    ap.add_argument("--discard", type=int, required=True)
    ap.add_argument("--average", type=int, required=True)
    ap.add_argument("--loss", choices=["seed", "h1"], default="seed")
    ap.add_argument("--storage", choices=["seed", "h1"], default="seed")
    ap.add_argument("--seeds", default="", help="comma-separated seeds to keep (default: all)")
    a = ap.parse_args()
    keep = {int(x) for x in a.seeds.split(",") if x}
    out = sys.stdout
    out.write("pressure_hat,gamma0_eff,storage_modulus,storage_modulus_err,loss_modulus,"
              "loss_modulus_err,mu,omega_hat_over_2pi,N,seed,job_id\n")
    rows = 0
    worst = 0.0
    for path in sorted(glob.glob(os.path.join(a.data_dir, "jobs", "*", "job.h5"))):
        with h5py.File(path, "r") as f:
            at = f.attrs
            if keep and int(at["seed"]) not in keep:
                continue
            s = int(at["samples_per_cycle"])
            sigma = f["series/sigma_xy"][()]
            cycles = len(sigma) // s
            if a.discard + a.average > cycles:
                sys.exit(f"{path}: {cycles} cycles, the window needs {a.discard + a.average}")
            g0 = float(at["gamma0_eff"])
            per = [cycle_moduli(sigma[c * s:(c + 1) * s], g0) for c in range(cycles)]
            own_first = int(at["cycles_discard"])
            names = ["storage_modulus", "loss_modulus", "storage_modulus_h1", "loss_modulus_h1"]
            own = [f["moduli/per_cycle/" + n][()] for n in names]
            for i in range(len(own[0])):
                mine = per[own_first + i]
                for q in range(4):
                    y = own[q][i]
                    worst = max(worst, abs(mine[q] - y) / max(abs(y), 1e-300))
            window = per[a.discard:a.discard + a.average]
            gs = mean_err([w[0] if a.storage == "seed" else w[2] for w in window])
            gl = mean_err([w[1] if a.loss == "seed" else w[3] for w in window])
            out.write(f"{float(at['pressure_hat']):.17g},{g0:.17g},{gs[0]:.17g},{gs[1]:.17g},"
                      f"{gl[0]:.17g},{gl[1]:.17g},{float(at['mu']):.17g},"
                      f"{float(at['omega_hat_over_2pi']):.17g},{int(at['N'])},{int(at['seed'])},"
                      f"{os.path.basename(os.path.dirname(path))[:12]}\n")
            rows += 1
    if worst > 1e-9:
        sys.exit(f"the read-off differs from the jobs' own per-cycle moduli by {worst:.3g} relative")
    print(f"# {rows} jobs, cycles [{a.discard}, {a.discard + a.average}), read-off check "
          f"{worst:.2g} relative", file=sys.stderr)


if __name__ == "__main__":
    main()
