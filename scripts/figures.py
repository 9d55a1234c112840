#!/usr/bin/python3
"""The seed paper's figures from a campaign export (or any table `grainsweep fit` reads).

    scripts/figures.py TABLE.csv [--fits FITS.json] [--out DIR]

TABLE.csv has the columns pressure_hat, gamma0_eff, storage_modulus, loss_modulus and
optionally storage_modulus_err, loss_modulus_err, mu, omega_hat_over_2pi, N (what
`grainsweep export ID --format csv` and `GET /api/campaigns/ID/results?format=csv` write).
FITS.json is the output of `grainsweep fits ID --json` or `grainsweep fit TABLE.csv --json`;
without it the collapses are drawn at beta = 1 and G'_res is the mean G' at gamma0/P <= 0.1.

For each fit group (mu, Omega, N) it writes, as PNG and PDF, into DIR (default: figures/):
  <group>-moduli      G' and G'' against gamma0 per pressure (log-log, error bars)
  <group>-collapse    G'/G'_res and G''/G'_res against gamma0/P^beta at the fitted beta', beta''
  <group>-g-res       G'_res against sqrt(P) with the fitted line G'_mu + a sqrt(P)
It prints the path of every file written. Needs Debian's python3-matplotlib and python3-numpy.
"""

import argparse
import csv
import json
import math
import os
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

PLATEAU_X_MAX = 0.1  # gamma0/P below which G' is the plateau G'_res (scheduler/fit/fit.h)


def number(text):
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def read_table(path):
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(line for line in f if not line.startswith("#"))]
    need = ["pressure_hat", "gamma0_eff", "storage_modulus", "loss_modulus"]
    if not rows:
        sys.exit(f"figures.py: {path}: no data rows")
    missing = [c for c in need if c not in rows[0]]
    if missing:
        sys.exit(f"figures.py: {path}: missing column(s) {', '.join(missing)}")
    points = []
    for r in rows:
        p = {k: number(r.get(k)) for k in need + ["storage_modulus_err", "loss_modulus_err",
                                                   "mu", "omega_hat_over_2pi", "N"]}
        if r.get("state", "done") not in ("", "done"):
            continue  # an export lists unfinished jobs too
        if not all(math.isfinite(p[k]) for k in need):
            continue
        points.append(p)
    return points


def group_key(p):
    return tuple(None if math.isnan(p[k]) else p[k] for k in ("mu", "omega_hat_over_2pi", "N"))


def same(a, b):
    if a is None or b is None:
        return a is None and b is None
    return abs(a - b) <= 1e-9 * max(abs(a), abs(b))


def find_fit(fits, key):
    for g in fits:
        if all(same(g.get(k), v) for k, v in zip(("mu", "omega_hat_over_2pi", "N"), key)):
            return g
    return None


def value(x):
    return x.get("value") if isinstance(x, dict) else None


def label(key):
    mu, omega, n = key
    show = lambda v, f: "unknown" if v is None else f(v)  # noqa: E731
    return (f"mu={show(mu, lambda v: f'{v:g}')}-omega={show(omega, lambda v: f'{v:g}')}"
            f"-N={show(n, lambda v: str(int(v)))}")


def by_pressure(points):
    curves = defaultdict(list)
    for p in points:
        curves[p["pressure_hat"]].append(p)
    for c in curves.values():
        c.sort(key=lambda p: p["gamma0_eff"])
    return dict(sorted(curves.items()))


def plateaus(curves, fit):
    if fit and fit.get("g_res", {}).get("plateaus"):
        table = {pl["pressure_hat"]: pl["value"] for pl in fit["g_res"]["plateaus"]}
        return {ph: v for ph, v in ((ph, next((v for k, v in table.items() if same(k, ph)), None))
                                    for ph in curves) if v}
    out = {}
    for ph, c in curves.items():
        low = [p["storage_modulus"] for p in c if p["gamma0_eff"] / ph <= PLATEAU_X_MAX]
        if low:
            out[ph] = sum(low) / len(low)
    return out


def errors(c, key):
    return [p[key + "_err"] if math.isfinite(p[key + "_err"]) else 0.0 for p in c]


def save(fig, out_dir, name, written):
    for ext in ("png", "pdf"):
        path = os.path.join(out_dir, f"{name}.{ext}")
        fig.savefig(path, dpi=120, bbox_inches="tight")
        written.append(path)
    plt.close(fig)


def moduli_figure(curves, title, colours):
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for (ph, c), colour in zip(curves.items(), colours):
        g0 = [p["gamma0_eff"] for p in c]
        for ax, key in zip(axes, ("storage_modulus", "loss_modulus")):
            ax.errorbar(g0, [p[key] for p in c], yerr=errors(c, key), fmt="o-", ms=3,
                        color=colour, label=f"P̂ = {ph:g}", capsize=2)
    for ax, name in zip(axes, ("G′ / k_n", "G″ / k_n")):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("γ₀")
        ax.set_ylabel(name)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    return fig


def collapse_figure(curves, g_res, beta_p, beta_pp, fit, title, colours):
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    provisional = fit is None or fit.get("status") != "final"
    for (ph, c), colour in zip(curves.items(), colours):
        if ph not in g_res:
            continue
        for ax, key, beta in zip(axes, ("storage_modulus", "loss_modulus"), (beta_p, beta_pp)):
            x = [p["gamma0_eff"] / ph ** beta for p in c]
            y = [p[key] / g_res[ph] for p in c]
            ax.errorbar(x, y, yerr=[e / g_res[ph] for e in errors(c, key)], fmt="o", ms=3,
                        color=colour, label=f"P̂ = {ph:g}", capsize=2)
    for ax, name, sym, beta in zip(axes, ("G′", "G″"), ("β′", "β″"), (beta_p, beta_pp)):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"γ₀ / P̂^{sym}   ({sym} = {beta:.3f})")
        ax.set_ylabel(f"{name} / G′_res")
    axes[0].legend(fontsize=8)
    fig.suptitle(title + ("   [provisional]" if provisional else ""))
    return fig


def g_res_figure(g_res, fit, title):
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    ps = sorted(g_res)
    errs = []
    table = fit.get("g_res", {}).get("plateaus", []) if fit else []
    for ph in ps:
        errs.append(next((pl.get("error") or 0.0 for pl in table if same(pl["pressure_hat"], ph)),
                         0.0))
    ax.errorbar([math.sqrt(p) for p in ps], [g_res[p] for p in ps], yerr=errs, fmt="o",
                capsize=3, label="G′_res (plateau)")
    offset = value(fit.get("g_res", {}).get("offset")) if fit else None
    slope = value(fit.get("g_res", {}).get("sqrt_coeff")) if fit else None
    if offset is not None and slope is not None and ps:
        xs = [0.0, math.sqrt(ps[-1]) * 1.05]
        ax.plot(xs, [offset + slope * x for x in xs], "-",
                label=f"G′_μ + a√P̂: G′_μ = {offset:.3f}, a = {slope:.2f}")
    ax.set_xlabel("√P̂")
    ax.set_ylabel("G′_res / k_n")
    ax.legend(fontsize=8)
    ax.set_title(title)
    return fig


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("table")
    ap.add_argument("--fits", help="fits JSON (grainsweep fits ID --json)")
    ap.add_argument("--out", default="figures", help="output directory (default: figures)")
    args = ap.parse_args()
    points = read_table(args.table)
    if not points:
        sys.exit(f"figures.py: {args.table}: no finished job with all four moduli columns")
    fits = []
    if args.fits:
        with open(args.fits) as f:
            fits = json.load(f)
        if isinstance(fits, dict):
            fits = fits.get("groups", fits.get("fits", []))
    os.makedirs(args.out, exist_ok=True)
    groups = defaultdict(list)
    for p in points:
        groups[group_key(p)].append(p)
    written = []
    for key, pts in sorted(groups.items(), key=lambda kv: str(kv[0])):
        fit = find_fit(fits, key)
        curves = by_pressure(pts)
        cmap = plt.get_cmap("viridis")
        colours = [cmap(i / max(1, len(curves) - 1)) for i in range(len(curves))]
        name = label(key)
        title = name.replace("-", "  ")
        save(moduli_figure(curves, title, colours), args.out, name + "-moduli", written)
        g_res = plateaus(curves, fit)
        beta_p = value(fit.get("beta_prime")) if fit else None
        beta_pp = value(fit.get("beta_double_prime")) if fit else None
        fig = collapse_figure(curves, g_res, beta_p or 1.0, beta_pp or 1.0, fit, title, colours)
        save(fig, args.out, name + "-collapse", written)
        save(g_res_figure(g_res, fit, title), args.out, name + "-g-res", written)
    for path in written:
        print(path)


if __name__ == "__main__":
    main()
