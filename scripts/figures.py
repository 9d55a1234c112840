#!/usr/bin/python3
"""The seed paper's figures (Sec. III) from a campaign export or any table `grainsweep fit` reads.

    scripts/figures.py TABLE.csv [--fits FITS.json] [--out DIR] [--format pdf,svg,png]

`grainsweep figures ID` runs this on a campaign's export and fits. TABLE.csv has the columns
pressure_hat, gamma0_eff, storage_modulus, loss_modulus and optionally storage_modulus_err,
loss_modulus_err, mu, omega_hat_over_2pi, N. FITS.json is `grainsweep fits ID --json` or
`grainsweep fit TABLE.csv --json`; without it the collapses are drawn at beta = 1, G'_res is the
mean G' at gamma0/P <= 0.1 and no window is shaded.

For each fit group (mu, Omega, N), e.g. omega1e-3_mu1_N512, it writes into DIR (default figures/):
  storage_modulus_<group>    G' against gamma0 per pressure (log-log)
  loss_modulus_<group>       G'' against gamma0 per pressure
  storage_collapse_<group>   G'/G'_res against gamma0/P^beta', the fitted window shaded, filled
                             markers for the points the fit used, and the master curve
  loss_collapse_<group>      G''/G'_res against gamma0/P^beta'', the same
  residual_modulus_<group>   G'_res against P with the fitted G'_mu + a P^(1/2)
each in every --format, and beside it <name>.json: what was drawn, read back from the plot
(series and their points, axis limits and labels, the shaded window, the master curve, the
points left out). Colours: viridis on log10 P over the fixed range [1e-5, 1e-1] (clamped).
Points that have no logarithm (a modulus <= 0) are left out of the log axes and counted in the
legend; error bars are cut at the axes, which are set by the data, not by the bars.
It prints the path of every file written.
"""

import os
import sys

SYSTEM_PYTHON = "/usr/bin/python3"
MISSING = "figures needs python3-matplotlib: apt-get install python3-matplotlib"


def plotting_modules_or_exit():
    """matplotlib and numpy, else /usr/bin/python3 in this interpreter's place, else a clear exit.

    A python3 earlier on the PATH (pyenv, a venv) seldom has Debian's matplotlib; the system one,
    which the shebang names, has. GS_FIGURES_NO_REEXEC (set by `grainsweep figures`, which chose
    the interpreter) keeps the one that runs.
    """
    try:
        import matplotlib  # noqa: F401
        import numpy  # noqa: F401
        return
    except ImportError as e:
        missing = e.name or str(e)
    if (os.path.abspath(sys.executable) != SYSTEM_PYTHON and os.access(SYSTEM_PYTHON, os.X_OK)
            and not os.environ.get("GS_FIGURES_NO_REEXEC")):
        os.environ["GS_FIGURES_NO_REEXEC"] = "1"
        print(f"figures.py: {sys.executable} has no {missing}; running {SYSTEM_PYTHON}",
              file=sys.stderr)
        sys.stderr.flush()
        os.execv(SYSTEM_PYTHON, [SYSTEM_PYTHON, os.path.abspath(__file__)] + sys.argv[1:])
    sys.exit(f"{MISSING} ({sys.executable} has no module {missing})")


plotting_modules_or_exit()

import argparse  # noqa: E402
import csv  # noqa: E402
import json  # noqa: E402
import logging  # noqa: E402
import math  # noqa: E402
from collections import defaultdict  # noqa: E402

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm, to_hex  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter  # noqa: E402

PLATEAU_X_MAX = 0.1  # gamma0/P below which G' is the plateau G'_res (scheduler/fit/fit.h)
MIN_RELATIVE_ERROR = 0.01  # the fit's error floor, also the master curve's weights'
P_RANGE = (1e-5, 1e-1)  # the colour map's fixed range, shared with the status page
COLOUR_MAP = "viridis"
MASTER_BANDWIDTH = 0.5  # of the master curve's Gaussian kernel, in ln x
MAX_LEGEND_PRESSURES = 8
FORMATS = ("pdf", "svg", "png")
KEYS = ("mu", "omega_hat_over_2pi", "N")

GAMMA0 = r"$\gamma_{0,\mathrm{eff}}$"
LABELS = {
    "storage_modulus": r"$G'/k_n$",
    "loss_modulus": r"$G''/k_n$",
}
SYMBOL = {"storage_modulus": "G'", "loss_modulus": "G''"}
BETA = {"storage_modulus": ("beta_prime", r"\beta'"), "loss_modulus": ("beta_double_prime",
                                                                       r"\beta''")}


# ---- the table and the fits -------------------------------------------------------------------

def number(text):
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def read_table(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
    need = ["pressure_hat", "gamma0_eff", "storage_modulus", "loss_modulus"]
    if not rows:
        sys.exit(f"figures.py: {path}: no data rows")
    missing = [c for c in need if c not in rows[0]]
    if missing:
        sys.exit(f"figures.py: {path}: missing column(s) {', '.join(missing)}")
    points = []
    for r in rows:
        if r.get("state", "done") not in ("", "done"):
            continue  # an export lists unfinished jobs too
        p = {k: number(r.get(k)) for k in need + ["storage_modulus_err", "loss_modulus_err"]
             + list(KEYS)}
        if all(math.isfinite(p[k]) for k in need):
            points.append(p)
    return points


def read_fits(path):
    if not path:
        return []
    with open(path) as f:
        fits = json.load(f)
    if isinstance(fits, dict):
        fits = fits.get("groups", fits.get("fits", []))
    return fits if isinstance(fits, list) else []


def group_key(p):
    return tuple(None if not math.isfinite(p[k]) or (k == "N" and p[k] == 0) else p[k]
                 for k in KEYS)


def same(a, b):
    """Equal within rounding (a pressure read back from a fit, an amplitude from a table)."""
    if a is None or b is None:
        return a is None and b is None
    return abs(a - b) <= 1e-7 * max(abs(a), abs(b))


def find_fit(fits, key):
    for g in fits:
        if isinstance(g, dict) and all(same(g.get(k), v) for k, v in zip(KEYS, key)):
            return g
    return None


def value(x):
    v = x.get("value") if isinstance(x, dict) else None
    return v if isinstance(v, (int, float)) else None


def seed_averaged(points):
    """One point per (P, gamma0): the mean over seeds, its error the larger of the seeds' standard
    error and the propagated own errors (fit.h, "Seeds")."""
    cells = defaultdict(list)
    for p in points:
        cells[(float(f"{p['pressure_hat']:.9g}"), float(f"{p['gamma0_eff']:.9g}"))].append(p)
    curves = defaultdict(list)  # keyed by the first pressure of each rounded value
    for same_cell in cells.values():
        ph, g0 = same_cell[0]["pressure_hat"], same_cell[0]["gamma0_eff"]
        avg = {"pressure_hat": ph, "gamma0_eff": g0, "seeds": len(same_cell)}
        for key in ("storage_modulus", "loss_modulus"):
            v = np.array([p[key] for p in same_cell])
            own = np.array([p[key + "_err"] for p in same_cell])
            err = math.sqrt(np.nansum(own ** 2)) / len(v) if np.isfinite(own).any() else 0.0
            if len(v) > 1:
                err = max(err, float(np.std(v, ddof=1)) / math.sqrt(len(v)))
            avg[key], avg[key + "_err"] = float(v.mean()), err
        curves[next((q for q in curves if same(q, ph)), ph)].append(avg)
    for c in curves.values():
        c.sort(key=lambda p: p["gamma0_eff"])
    return dict(sorted(curves.items()))


def plateaus(curves, fit):
    """G'_res per pressure: the fit's plateaus, else the mean G' at gamma0/P <= 0.1."""
    table = (fit or {}).get("g_res", {}).get("plateaus") or []
    out = {}
    for ph, c in curves.items():
        fitted = [pl for pl in table if same(pl.get("pressure_hat"), ph) and value(pl)]
        if fitted:
            out[ph] = (fitted[0]["value"], fitted[0].get("error") or 0.0)
        elif not table:
            low = [p["storage_modulus"] for p in c if p["gamma0_eff"] / ph <= PLATEAU_X_MAX]
            if low and sum(low) > 0:
                out[ph] = (sum(low) / len(low), 0.0)
    return out


# ---- text --------------------------------------------------------------------------------------

def decade_parts(v):
    e = math.floor(math.log10(abs(v)))
    m = v / 10 ** e
    if round(m, 6) >= 10:
        m, e = m / 10, e + 1
    return float(f"{m:.3g}"), e


def tex_number(v):
    if v == 0 or 0.01 <= abs(v) < 1000:
        return f"{v:g}"
    m, e = decade_parts(v)
    return f"10^{{{e}}}" if m == 1 else f"{m:g}\\times10^{{{e}}}"


def file_number(v):
    if v == 0 or 0.01 <= abs(v) < 1000:
        return f"{v:g}"
    m, e = decade_parts(v)
    return f"{m:g}e{e}"


def plus_minus(v, e):
    """'v \\pm e', e to two significant digits and v to the same decimal place (as `fits`)."""
    if v is None:
        return "n/a"
    if not e or not math.isfinite(e) or e <= 0:
        return f"{v:.4g}"
    decimals = max(0, 1 - math.floor(math.log10(e)))
    return f"{v:.{decimals}f} \\pm {e:.{decimals}f}"


def group_name(key):
    mu, omega, n = key
    parts = []
    if omega is not None:
        parts.append("omega" + file_number(omega))
    if mu is not None:
        parts.append("mu" + file_number(mu))
    if n is not None:
        parts.append(f"N{int(n)}")
    return "_".join(parts) or "all"


def group_title(key, fit):
    mu, omega, n = key
    parts = []
    if mu is not None:
        parts.append(rf"$\mu = {tex_number(mu)}$")
    if omega is not None:
        parts.append(rf"$\hat\Omega/2\pi = {tex_number(omega)}$")
    if n is not None:
        parts.append(rf"$N = {int(n)}$")
    status = (fit or {}).get("status")
    title = ", ".join(parts)
    if fit is None:
        return f"{title} (no fit)"
    return title if status == "final" else f"{title} ({status})"


# ---- drawing -----------------------------------------------------------------------------------

class Drawn:
    """One figure and the artists whose data the sidecar JSON reads back."""

    def __init__(self, name, title):
        self.name = name
        self.fig, self.ax = plt.subplots(figsize=(4.2, 3.1))
        self.ax.set_title(title, fontsize=8)
        self.series = []  # (pressure_hat, label, Line2D of all points, Line2D of in-window ones)
        self.dropped = 0
        self.cut_bars = 0
        self.window = None
        self.window_note = None
        self.master = []
        self.fit_line = None
        self.notes = []
        self.extra = {}


def colour_of(ph):
    norm = LogNorm(*P_RANGE, clip=True)
    return plt.get_cmap(COLOUR_MAP)(float(norm(ph)))


def padded_log_limits(values, fraction=0.06):
    lo, hi = math.log10(min(values)), math.log10(max(values))
    pad = max(fraction * (hi - lo), 0.05)
    return 10 ** (lo - pad), 10 ** (hi + pad)


def positive(xs, ys, es):
    """The points a log axis can show and how many it cannot (y <= 0 or not finite)."""
    kept = [(x, y, e) for x, y, e in zip(xs, ys, es)
            if x > 0 and y > 0 and math.isfinite(x) and math.isfinite(y)]
    return kept, len(xs) - len(kept)


def cut_bars(d, ys, es, ylim):
    """Error bars within the axes: each end at most at the axis, so no bar sets the limits."""
    lo_bar, hi_bar = [], []
    for y, e in zip(ys, es):
        e = e if math.isfinite(e) and e > 0 else 0.0
        low, high = max(y - e, ylim[0]), min(y + e, ylim[1])
        d.cut_bars += (y - e < ylim[0]) or (y + e > ylim[1])
        lo_bar.append(y - low)
        hi_bar.append(high - y)
    return [lo_bar, hi_bar]


def draw_points(d, drawn, ylim, lines):
    """drawn: [(ph, label, xs, ys, errors, in_window flags or None)] already positive."""
    for ph, label, xs, ys, es, inside in drawn:
        colour = colour_of(ph)
        d.ax.errorbar(xs, ys, yerr=cut_bars(d, ys, es, ylim), fmt="none", ecolor=colour,
                      elinewidth=0.7, capsize=1.5, zorder=2)
        style = "-" if lines else "none"
        face = "white" if inside is not None else colour
        (every,) = d.ax.plot(xs, ys, linestyle=style, lw=0.8, marker="o", ms=3.2, color=colour,
                             mfc=face, mew=0.8, label=label if inside is None else None,
                             zorder=3)
        used = None
        if inside is not None:
            ux = [x for x, f in zip(xs, inside) if f]
            uy = [y for y, f in zip(ys, inside) if f]
            (used,) = d.ax.plot(ux, uy, linestyle="none", marker="o", ms=3.2, color=colour,
                                mew=0.8, label=label, zorder=4)
        d.series.append((ph, label, every, used))


def finish_axes(d, xlabel, ylabel, xlim, ylim):
    ax = d.ax
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.tick_params(labelsize=7)
    mappable = plt.cm.ScalarMappable(norm=LogNorm(*P_RANGE), cmap=COLOUR_MAP)
    bar = d.fig.colorbar(mappable, ax=ax, pad=0.02)
    bar.set_label(r"$\hat P$", fontsize=8)
    bar.ax.tick_params(labelsize=7)
    for ph, *_ in d.series:  # which pressures the figure shows
        bar.ax.axhline(min(max(ph, P_RANGE[0]), P_RANGE[1]), color="white", lw=0.8)
    d.colorbar = bar


def legend(d, what, pressures=True):
    """Pressures (unless too many, or `pressures` is false: the colour bar marks them), the
    window and master curve, then the counts of what is not shown and the notes."""
    handles, labels = d.ax.get_legend_handles_labels()
    if not pressures or len(d.series) > MAX_LEGEND_PRESSURES:
        keep = [i for i, lb in enumerate(labels) if not lb.startswith(r"$\hat P")]
        handles, labels = [handles[i] for i in keep], [labels[i] for i in keep]
    blank = Line2D([], [], linestyle="none", marker="")
    if d.window is not None:
        handles += [Line2D([], [], linestyle="none", marker="o", ms=3.2, color="0.3"),
                    Line2D([], [], linestyle="none", marker="o", ms=3.2, color="0.3", mfc="white")]
        labels += ["in the fit", "not in the fit"]
    if d.dropped:
        handles.append(blank)
        labels.append(f"{d.dropped} point{'s' * (d.dropped != 1)} with ${what} \\leq 0$ "
                      "not shown")
    if d.cut_bars:
        handles.append(blank)
        labels.append(f"{d.cut_bars} error bar{'s' * (d.cut_bars != 1)} cut at the axes")
    for note in d.notes:
        handles.append(blank)
        labels.append(note)
    if handles:
        d.ax.legend(handles, labels, fontsize=5.5, frameon=False, loc="best", handlelength=1.6)


def moduli_figure(name, title, curves, key):
    d = Drawn(name, title)
    drawn, ys_all, xs_all = [], [], []
    for ph, c in curves.items():
        kept, dropped = positive([p["gamma0_eff"] for p in c], [p[key] for p in c],
                                 [p[key + "_err"] for p in c])
        d.dropped += dropped
        if kept:
            xs, ys, es = map(list, zip(*kept))
            drawn.append((ph, rf"$\hat P = {tex_number(ph)}$", xs, ys, es, None))
            xs_all += xs
            ys_all += ys
    if not ys_all:
        d.notes.append(f"no point with ${SYMBOL[key]} > 0$")
        xs_all, ys_all = [1e-6, 1], [1e-3, 1]
    ylim = padded_log_limits(ys_all)
    draw_points(d, drawn, ylim, lines=True)
    finish_axes(d, GAMMA0, LABELS[key], padded_log_limits(xs_all), ylim)
    legend(d, SYMBOL[key])
    return d


def in_window(spans, ph, g0):
    for s in spans:
        if same(s.get("pressure_hat"), ph) and \
                s["gamma0_from"] * (1 - 1e-7) <= g0 <= s["gamma0_to"] * (1 + 1e-7):
            return True
    return False


def master_curve(xs, ys, es):
    """The collapse's master curve: a local-linear fit of ln y against ln x through every
    pressure's points, Gaussian kernel weights times inverse variances (errors floored at 1%, as
    in the fit), drawn where at least three points lie within a bandwidth."""
    lx, ly = np.log(xs), np.log(ys)
    rel = np.maximum(np.nan_to_num(np.asarray(es) / np.asarray(ys), nan=0.0), MIN_RELATIVE_ERROR)
    out_x, out_y = [], []
    for g in np.linspace(lx.min(), lx.max(), 240):
        if np.count_nonzero(np.abs(lx - g) <= MASTER_BANDWIDTH) < 3:
            continue
        w = np.exp(-0.5 * ((lx - g) / MASTER_BANDWIDTH) ** 2) / rel ** 2
        d = lx - g
        s0, s1, s2 = w.sum(), (w * d).sum(), (w * d * d).sum()
        t0, t1 = (w * ly).sum(), (w * d * ly).sum()
        det = s0 * s2 - s1 * s1
        level = (s2 * t0 - s1 * t1) / det if det > 1e-12 * s0 * s2 else t0 / s0
        out_x.append(math.exp(g))
        out_y.append(math.exp(float(level)))
    return out_x, out_y


def collapse_figure(name, title, curves, g_res, fit, key):
    d = Drawn(name, title)
    exponent_key, beta_tex = BETA[key]
    exponent = (fit or {}).get(exponent_key) or {}
    beta = value(exponent)
    spans = exponent.get("window") if isinstance(exponent.get("window"), list) else None
    if beta is None:
        d.notes.append(f"${beta_tex}$ not fitted: drawn at 1")
        beta = 1.0
        spans = None
    else:
        d.notes.append(f"${beta_tex} = {plus_minus(beta, value({'value': exponent.get('error')}))}$")
    if fit is not None and spans is None and value(exponent) is not None:
        d.window_note = "fitted window not recorded by this fit (fit-3 or older)"
        d.notes.append(d.window_note)
    drawn, every = [], []
    for ph, c in curves.items():
        if ph not in g_res:
            continue
        norm = g_res[ph][0]
        kept, dropped = positive([p["gamma0_eff"] / ph ** beta for p in c],
                                 [p[key] / norm for p in c], [p[key + "_err"] / norm for p in c])
        d.dropped += dropped
        if not kept:
            continue
        xs, ys, es = map(list, zip(*kept))
        inside = None
        if spans is not None:
            inside = [in_window(spans, ph, x * ph ** beta) for x in xs]
        drawn.append((ph, rf"$\hat P = {tex_number(ph)}$", xs, ys, es, inside))
        every += kept
    if not every:
        d.notes.append("no pressure with a plateau $G'_{\\mathrm{res}}$")
        every = [(1e-3, 1e-3, 0), (10, 1, 0)]
    xs_all, ys_all, es_all = map(list, zip(*every))
    mx, my = master_curve(xs_all, ys_all, es_all) if drawn else ([], [])
    ylim = padded_log_limits(ys_all + my)
    xlim = padded_log_limits(xs_all)
    if spans:
        lo = min(s["gamma0_from"] / s["pressure_hat"] ** beta for s in spans)
        hi = max(s["gamma0_to"] / s["pressure_hat"] ** beta for s in spans)
        d.window = d.ax.axvspan(lo, hi, color="0.6", alpha=0.18, lw=0, zorder=0,
                                label="fitted window")
    draw_points(d, drawn, ylim, lines=False)
    if mx:
        d.master = master_segments(d, mx, my)
    finish_axes(d, GAMMA0[:-1] + rf"/\hat P^{{{beta_tex}}}$",
                rf"${SYMBOL[key]}/G'_{{\mathrm{{res}}}}$", xlim, ylim)
    legend(d, SYMBOL[key], pressures=False)
    return d


def master_segments(d, mx, my):
    """Solid inside the fitted window (where the collapse was fitted), dashed outside it."""
    if d.window is None:
        (line,) = d.ax.plot(mx, my, "-", color="black", lw=1.1, label="master curve", zorder=5)
        return [line]
    lo, hi = window_extent(d.window)
    lines, first = [], True
    for part in ("below", "inside", "above"):
        pick = {"below": lambda x: x <= lo, "inside": lambda x: lo <= x <= hi,
                "above": lambda x: x >= hi}[part]
        xs = [x for x in mx if pick(x)]
        ys = [y for x, y in zip(mx, my) if pick(x)]
        if len(xs) < 2:
            continue
        inside = part == "inside"
        label = "master curve" if inside and first else None
        (line,) = d.ax.plot(xs, ys, "-" if inside else "--", color="black",
                            lw=1.1 if inside else 0.8, label=label, zorder=5)
        first = first and not inside
        lines.append(line)
    return lines


def window_extent(patch):
    xs = [float(v[0]) for v in patch.get_xy()] if hasattr(patch, "get_xy") else []
    if not xs or not all(math.isfinite(x) for x in xs):
        return patch.get_x(), patch.get_x() + patch.get_width()
    return min(xs), max(xs)


def residual_figure(name, title, g_res, fit):
    d = Drawn(name, title)
    ps = sorted(g_res)
    kept, dropped = positive(ps, [g_res[p][0] for p in ps], [g_res[p][1] for p in ps])
    d.dropped += dropped
    if not kept:
        d.notes.append("no plateau $G'_{\\mathrm{res}}$")
        kept = [(1e-4, 0.2, 0), (1e-2, 0.4, 0)]
    xs, ys, es = map(list, zip(*kept))
    ylim = padded_log_limits(ys, 0.25)
    res = (fit or {}).get("g_res") or {}
    offset, coeff = value(res.get("offset")), value(res.get("sqrt_coeff"))
    xlim = padded_log_limits(xs, 0.15)
    if offset is not None and coeff is not None:
        fx = list(np.geomspace(xlim[0], xlim[1], 100))
        fy = [offset + coeff * math.sqrt(x) for x in fx]
        ylim = padded_log_limits(ys + [y for y in fy if y > 0], 0.1)
        label = (r"$G'_\mu + a\hat P^{1/2}$: "
                 rf"$G'_\mu = {plus_minus(offset, value({'value': res['offset'].get('error')}))}$, "
                 rf"$a = {plus_minus(coeff, value({'value': res['sqrt_coeff'].get('error')}))}$")
        (d.fit_line,) = d.ax.plot(fx, fy, "-", color="black", lw=1.0, label=label, zorder=1)
    elif fit is not None:
        d.notes.append("$G'_\\mu + a\\hat P^{1/2}$ not fitted")
    drawn = [(x, rf"$\hat P = {tex_number(x)}$", [x], [y], [e], None)
             for x, y, e in zip(xs, ys, es)]
    draw_points(d, drawn, ylim, lines=False)
    finish_axes(d, r"$\hat P$", r"$G'_{\mathrm{res}}/k_n$", xlim, ylim)
    d.ax.set_yscale("linear")
    d.ax.set_ylim(*ylim)
    if math.log10(xlim[1] / xlim[0]) < 2.5:  # too few decades to read P off their ticks alone
        d.ax.xaxis.set_major_locator(LogLocator(subs=(1, 2, 5)))
        d.ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"${tex_number(v)}$"))
        d.ax.xaxis.set_minor_formatter(NullFormatter())
    legend(d, r"G'_{\mathrm{res}}")
    return d


# ---- output ------------------------------------------------------------------------------------

def floats(values):
    return [float(f"{float(v):.10g}") for v in values]


def what_was_drawn(d, key, files):
    """The sidecar: read from the artists and axes as drawn, not from what was meant to be."""
    d.fig.canvas.draw()
    ax = d.ax
    series = []
    for ph, label, every, used in d.series:
        series.append({
            "pressure_hat": ph,
            "label": label,
            "colour": to_hex(every.get_color()),
            "points": len(every.get_xdata()),
            "in_window": None if used is None else len(used.get_xdata()),
            "x": floats(every.get_xdata()),
            "y": floats(every.get_ydata()),
        })
    legend_box = ax.get_legend()
    window = None
    if d.window is not None:
        lo, hi = window_extent(d.window)
        window = {"x_from": lo, "x_to": hi, "label": d.window.get_label()}
    master = None
    if d.master:
        mx = [x for line in d.master for x in line.get_xdata()]
        solid = [line for line in d.master if line.get_linestyle() == "-"]
        master = {"points": len(mx), "x_from": min(mx), "x_to": max(mx),
                  "solid_x_from": min(min(line.get_xdata()) for line in solid) if solid else None,
                  "solid_x_to": max(max(line.get_xdata()) for line in solid) if solid else None,
                  "rule": f"Gaussian kernel mean of ln y over ln x, bandwidth {MASTER_BANDWIDTH}"}
    fit_line = None
    if d.fit_line is not None:
        fit_line = {"label": d.fit_line.get_label(), "points": len(d.fit_line.get_xdata()),
                    "x": floats(d.fit_line.get_xdata()[::33]),
                    "y": floats(d.fit_line.get_ydata()[::33])}
    bar = d.colorbar
    return {
        "figure": d.name,
        "group": dict(zip(KEYS, key)),
        "files": files,
        "title": ax.get_title(),
        "xlabel": ax.get_xlabel(),
        "ylabel": ax.get_ylabel(),
        "xscale": ax.get_xscale(),
        "yscale": ax.get_yscale(),
        "xlim": floats(ax.get_xlim()),
        "ylim": floats(ax.get_ylim()),
        "series": series,
        "points": sum(s["points"] for s in series),
        "dropped_non_positive": d.dropped,
        "error_bars_cut": d.cut_bars,
        "legend": [t.get_text() for t in legend_box.get_texts()] if legend_box else [],
        "window": window,
        "window_note": d.window_note,
        "master_curve": master,
        "fit_line": fit_line,
        "colorbar": {"label": bar.ax.get_ylabel(), "cmap": bar.mappable.get_cmap().name,
                     "vmin": float(bar.mappable.norm.vmin), "vmax": float(bar.mappable.norm.vmax)},
    }


def save(d, key, out_dir, formats, written):
    files = []
    for ext in formats:
        path = os.path.join(out_dir, f"{d.name}.{ext}")
        d.fig.savefig(path, dpi=200, bbox_inches="tight")
        files.append(path)
    sidecar = os.path.join(out_dir, f"{d.name}.json")
    with open(sidecar, "w") as f:
        json.dump(what_was_drawn(d, key, [os.path.basename(p) for p in files]), f, indent=1)
        f.write("\n")
    plt.close(d.fig)
    written += files + [sidecar]


def formats_of(text):
    formats = [f.strip().lower() for f in text.split(",") if f.strip()]
    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        sys.exit(f"figures.py: --format: {', '.join(bad) or 'none given'}: "
                 f"expected a comma-separated list of {', '.join(FORMATS)}")
    return list(dict.fromkeys(formats))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("table")
    ap.add_argument("--fits", help="fits JSON (grainsweep fits ID --json)")
    ap.add_argument("--out", default="figures", help="output directory (default: figures)")
    ap.add_argument("--format", default=",".join(FORMATS),
                    help="comma-separated: pdf, svg, png (default: all three)")
    ap.add_argument("--source", help="what the table is, for messages (default: its path)")
    args = ap.parse_args()
    formats = formats_of(args.format)
    points = read_table(args.table)
    if not points:
        sys.exit(f"figures.py: {args.source or args.table}: no finished job with all four moduli "
                 "columns yet")
    fits = read_fits(args.fits)
    # TrueType (Type 42) fonts in the PDF: journals refuse matplotlib's default Type 3. Subsetting
    # them, fontTools warns of the DejaVu fonts' old timestamps, which say nothing of the figure.
    logging.getLogger("fontTools").setLevel(logging.ERROR)
    plt.rcParams.update({"font.size": 8, "mathtext.fontset": "dejavusans",
                         "savefig.pad_inches": 0.03, "pdf.fonttype": 42})
    os.makedirs(args.out, exist_ok=True)
    groups = defaultdict(list)
    for p in points:
        groups[group_key(p)].append(p)
    written = []
    for key, pts in sorted(groups.items(), key=lambda kv: str(kv[0])):
        fit = find_fit(fits, key)
        curves = seed_averaged(pts)
        g_res = plateaus(curves, fit)
        name, title = group_name(key), group_title(key, fit)
        for what in ("storage_modulus", "loss_modulus"):
            save(moduli_figure(f"{what}_{name}", title, curves, what), key, args.out, formats,
                 written)
        for what, stem in (("storage_modulus", "storage"), ("loss_modulus", "loss")):
            save(collapse_figure(f"{stem}_collapse_{name}", title, curves, g_res, fit, what), key,
                 args.out, formats, written)
        save(residual_figure(f"residual_modulus_{name}", title, g_res, fit), key, args.out,
             formats, written)
    for path in written:
        print(path)


if __name__ == "__main__":
    main()
