#!/usr/bin/python3
"""Checks what scripts/figures.py drew (the JSON beside each figure) against the table and the
fit it was given, computed here independently: labels, points per pressure, points left out,
axis limits, colours, the shaded window and the points in it, the master curve.

    figures_check.py TABLE.csv FITS.json|- DIR LIST

Prints one line per failed check and exits 1 if any failed.
"""

import csv
import json
import math
import os
import sys

from matplotlib import colormaps
from matplotlib.colors import LogNorm, to_hex

GROUP = "omega1e-3_mu1_N512"
NAMES = ["storage_modulus", "loss_modulus", "storage_collapse", "loss_collapse",
         "residual_modulus"]
MAGIC = {"pdf": b"%PDF", "png": b"\x89PNG", "svg": b"<?xml"}
failures = []


def check(ok, what):
    if not ok:
        failures.append(what)
    return ok


def close(a, b, rel=1e-6):
    return abs(a - b) <= rel * max(abs(a), abs(b))


def table(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    curves = {}
    for r in rows:
        p = {k: float(v) for k, v in r.items() if v not in ("", None)}
        curves.setdefault(p["pressure_hat"], []).append(p)
    for c in curves.values():
        c.sort(key=lambda p: p["gamma0_eff"])
    return curves


def load(out, name):
    with open(os.path.join(out, f"{name}_{GROUP}.json")) as f:
        return json.load(f)


def check_files(out, listed, formats):
    expected = set()
    for name in NAMES:
        stem = os.path.join(out, f"{name}_{GROUP}")
        expected |= {f"{stem}.{ext}" for ext in formats} | {f"{stem}.json"}
    check(set(listed) == expected and len(listed) == len(expected),
          f"listed files {sorted(listed)} are not {sorted(expected)}")
    for path in expected:
        if not check(os.path.isfile(path), f"{path} missing"):
            continue
        check("=" not in os.path.basename(path), f"{path}: '=' in the file name")
        ext = path.rsplit(".", 1)[1]
        if ext in MAGIC:
            with open(path, "rb") as f:
                head = f.read(5)
            check(head.startswith(MAGIC[ext]), f"{path} is not a {ext} ({head!r})")
            check(os.path.getsize(path) > 5000, f"{path} is nearly empty")


def check_common(d, what):
    for key in ("xlabel", "ylabel", "title"):
        text = d[key]
        check(text.count("$") >= 2 and text.count("$") % 2 == 0,
              f"{what}: {key} {text!r} is not mathtext")
        check(not any(c in text for c in "′″γβΩ") and "=" not in text.replace(" = ", ""),
              f"{what}: {key} {text!r} has plain-text symbols")
    check(r"\hat\Omega/2\pi = 10^{-3}" in d["title"] and r"\mu = 1" in d["title"],
          f"{what}: title {d['title']!r} does not name mu and Omega")
    bar = d["colorbar"]
    check(bar["cmap"] == "viridis" and close(bar["vmin"], 1e-5) and close(bar["vmax"], 1e-1)
          and bar["label"] == r"$\hat P$", f"{what}: colour bar {bar}")
    norm, cmap = LogNorm(1e-5, 1e-1, clip=True), colormaps["viridis"]
    for s in d["series"]:
        check(s["colour"] == to_hex(cmap(float(norm(s["pressure_hat"])))),
              f"{what}: P = {s['pressure_hat']} coloured {s['colour']}, not by log10 P")


def positive(curve, key, x_of=lambda p: p["gamma0_eff"], y_of=None):
    y_of = y_of or (lambda p: p[key])
    return [(x_of(p), y_of(p)) for p in curve if y_of(p) > 0]


def check_moduli(out, curves):
    for name, key, sym in (("storage_modulus", "storage_modulus", "G'"),
                           ("loss_modulus", "loss_modulus", "G''")):
        d = load(out, name)
        check_common(d, name)
        check(d["xlabel"] == r"$\gamma_{0,\mathrm{eff}}$" and d["ylabel"] == f"${sym}/k_n$",
              f"{name}: labels {d['xlabel']!r} {d['ylabel']!r}")
        check(d["xscale"] == d["yscale"] == "log", f"{name}: not log-log")
        check(len(d["series"]) == len(curves), f"{name}: {len(d['series'])} series")
        dropped = 0
        for s, (ph, c) in zip(d["series"], sorted(curves.items())):
            pts = positive(c, key)
            dropped += len(c) - len(pts)
            check(close(s["pressure_hat"], ph), f"{name}: series P = {s['pressure_hat']}")
            check(s["points"] == len(pts), f"{name}: P = {ph}: {s['points']} points drawn, "
                                           f"{len(pts)} positive in the table")
            check(all(close(a, x) and close(b, y) for a, b, (x, y) in zip(s["x"], s["y"], pts)),
                  f"{name}: P = {ph}: the points drawn are not the table's")
        check(d["dropped_non_positive"] == dropped,
              f"{name}: {d['dropped_non_positive']} left out, {dropped} non-positive")
        if dropped:
            note = f"{dropped} point{'s' * (dropped != 1)} with ${sym} \\leq 0$ not shown"
            check(note in d["legend"], f"{name}: legend {d['legend']} lacks {note!r}")
        ys = [y for s in d["series"] for y in s["y"]]
        lo, hi = d["ylim"]
        check(min(ys) / 2 < lo <= min(ys) and max(ys) <= hi < 2 * max(ys),
              f"{name}: y limits {d['ylim']} not set by the data [{min(ys)}, {max(ys)}]")


def check_collapse(out, curves, fit):
    for name, key, exponent, tex in (("storage_collapse", "storage_modulus", "beta_prime", "'"),
                                     ("loss_collapse", "loss_modulus", "beta_double_prime", "''")):
        d = load(out, name)
        check_common(d, name)
        check(d["xlabel"] == rf"$\gamma_{{0,\mathrm{{eff}}}}/\hat P^{{\beta{tex}}}$",
              f"{name}: x label {d['xlabel']!r}")
        sym = "G'" if key == "storage_modulus" else "G''"
        check(d["ylabel"] == rf"${sym}/G'_{{\mathrm{{res}}}}$", f"{name}: y label {d['ylabel']!r}")
        if fit is None:
            check(d["window"] is None, f"{name}: a window without a fit")
            check(f"$\\beta{tex}$ not fitted: drawn at 1" in d["legend"],
                  f"{name}: legend {d['legend']} does not say beta = 1")
            continue
        beta = fit[exponent]["value"]
        plateau = {pl["pressure_hat"]: pl["value"] for pl in fit["g_res"]["plateaus"]}
        spans = {w["pressure_hat"]: w for w in fit[exponent]["window"]}
        for s in d["series"]:
            ph = s["pressure_hat"]
            g_res = next(v for p, v in plateau.items() if close(p, ph))
            pts = positive(curves[ph], key, lambda p: p["gamma0_eff"] / ph ** beta,
                           lambda p: p[key] / g_res)
            check(s["points"] == len(pts), f"{name}: P = {ph}: {s['points']} points, "
                                           f"{len(pts)} positive")
            check(all(close(a, x) and close(b, y) for a, b, (x, y) in zip(s["x"], s["y"], pts)),
                  f"{name}: P = {ph}: points not at gamma0/P^beta, G/G'_res")
            span = next(w for p, w in spans.items() if close(p, ph))
            check(s["in_window"] == span["points"],
                  f"{name}: P = {ph}: {s['in_window']} drawn as fitted, the fit used "
                  f"{span['points']}")
        lo = min(w["gamma0_from"] / w["pressure_hat"] ** beta for w in spans.values())
        hi = max(w["gamma0_to"] / w["pressure_hat"] ** beta for w in spans.values())
        w = d["window"]
        check(w is not None and close(w["x_from"], lo) and close(w["x_to"], hi),
              f"{name}: shaded window {w}, fitted [{lo}, {hi}]")
        m = d["master_curve"]
        check(m is not None and m["points"] > 50 and "master curve" in d["legend"],
              f"{name}: master curve {m}")
        if m and w:
            check(w["x_from"] * 0.999 <= m["solid_x_from"] and m["solid_x_to"] <= w["x_to"] * 1.001,
                  f"{name}: solid master curve [{m['solid_x_from']}, {m['solid_x_to']}] outside "
                  "the window")
        error = fit[exponent]["error"]
        check(any(f"\\beta{tex} = " in t and f"{beta:.3f}"[:4] in t for t in d["legend"]),
              f"{name}: legend {d['legend']} does not give beta = {beta} ± {error}")


def check_residual(out, fit):
    d = load(out, "residual_modulus")
    check_common(d, "residual_modulus")
    check(d["xlabel"] == r"$\hat P$" and d["ylabel"] == r"$G'_{\mathrm{res}}/k_n$",
          f"residual_modulus: labels {d['xlabel']!r} {d['ylabel']!r}")
    if fit is None:
        check(d["fit_line"] is None, "residual_modulus: a fit line without a fit")
        return
    offset, coeff = fit["g_res"]["offset"]["value"], fit["g_res"]["sqrt_coeff"]["value"]
    line = d["fit_line"]
    check(line is not None and all(close(y, offset + coeff * math.sqrt(x), 1e-6)
                                   for x, y in zip(line["x"], line["y"])),
          f"residual_modulus: fit line {line} is not G'_mu + a sqrt(P)")
    plateaus = sorted((pl["pressure_hat"], pl["value"]) for pl in fit["g_res"]["plateaus"])
    drawn = sorted((s["x"][0], s["y"][0]) for s in d["series"])
    check(len(drawn) == len(plateaus) and all(close(a, c) and close(b, e) for (a, b), (c, e)
                                               in zip(drawn, plateaus)),
          f"residual_modulus: points {drawn}, plateaus {plateaus}")


def main():
    table_path, fits_path, out, listing = sys.argv[1:5]
    formats = sys.argv[5].split(",") if len(sys.argv) > 5 else ["pdf", "svg", "png"]
    curves = table(table_path)
    fit = None
    if fits_path != "-":
        with open(fits_path) as f:
            fit = json.load(f)[0]
    with open(listing) as f:
        listed = [line.strip() for line in f if line.strip()]
    check_files(out, listed, formats)
    if not failures:
        check_moduli(out, curves)
        check_collapse(out, curves, fit)
        check_residual(out, fit)
    for f in failures:
        print("FAIL:", f)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
