// The status page's plotting helpers, free of the page's state: axis ticks and their labels
// (10^n on log axes, the digits a step needs on linear ones), numbers in text (3.94×10⁹), the
// colour of a pressure (viridis over log10 P̂ in [1e-5, 1e-1], as scripts/figures.py), and the
// downloads of a plot (SVG drawn by Chart.js into a recording context, PNG, CSV of its data).
// Loaded by index.html as a plain script (window.GsPlots); web/tests/plots.test.mjs runs it in
// node.
(function (root) {
"use strict";

const SUPERSCRIPT = { "-": "\u207b", "0": "\u2070", "1": "\u00b9", "2": "\u00b2", "3": "\u00b3",
                      "4": "\u2074", "5": "\u2075", "6": "\u2076", "7": "\u2077", "8": "\u2078",
                      "9": "\u2079" };
function superscript(n) { return String(n).split("").map(c => SUPERSCRIPT[c] || c).join(""); }
function power(n) { return "10" + superscript(n); }

// Trailing zeros of a fixed-point text dropped ("2.500" -> "2.5", "3.0" -> "3").
function trim(text) {
  return text.includes(".") && !text.includes("e") ? text.replace(/0+$/, "").replace(/\.$/, "") : text;
}

// A number in running text: `digits` significant digits, as m×10ⁿ outside [1e-3, 1e4).
function sci(v, digits) {
  if (typeof v !== "number" || !isFinite(v)) return v === null || v === undefined ? "" : String(v);
  digits = digits || 3;
  if (v === 0) return "0";
  const a = Math.abs(v);
  if (a >= 1e-3 && a < 1e4) return String(Number(v.toPrecision(digits)));
  let n = Math.floor(Math.log10(a));
  let m = v / Math.pow(10, n);
  if (Math.abs(Number(m.toPrecision(digits))) >= 10) { m /= 10; n += 1; }
  const mant = trim(m.toPrecision(digits)).replace(/^-/, "\u2212");
  return (mant === "1" ? "" : mant === "\u22121" ? "\u2212" : mant + "\u00d7") + power(n);
}

// ---- log axes: whole decades, a labelled tick at every 10ⁿ (every other beyond 8 decades),
// unlabelled ones at 2..9×10ⁿ, and 2×, 5× labelled too when the axis spans one decade only.
function decade(n) { return Number("1e" + n); }  // exact, unlike Math.pow(10, -4)
function decades(values) {
  const v = values.filter(x => typeof x === "number" && x > 0 && isFinite(x));
  if (!v.length) return null;
  let lo = Math.floor(Math.log10(Math.min(...v)) + 1e-9);
  let hi = Math.ceil(Math.log10(Math.max(...v)) - 1e-9);
  if (hi <= lo) hi = lo + 1;
  return { lo, hi, min: decade(lo), max: decade(hi) };
}
function logTicks(lo, hi) {
  const ticks = [];
  const span = hi - lo;
  const every = span > 8 ? 2 : 1;
  for (let n = lo; n <= hi; ++n) {
    ticks.push({ value: decade(n), label: (n - lo) % every === 0 ? power(n) : "", major: true });
    if (n === hi) break;
    for (let k = 2; k <= 9; ++k) {
      const label = span <= 1 && (k === 2 || k === 5) ? k + "\u00d7" + power(n) : "";
      ticks.push({ value: Number(k + "e" + n), label, major: false });
    }
  }
  return ticks;
}
// A Chart.js logarithmic scale over the decades holding `values`.
function logAxis(title, values, extra) {
  const d = decades(values) || { lo: -1, hi: 0, min: 0.1, max: 1 };
  const ticks = logTicks(d.lo, d.hi);
  const labels = new Map(ticks.map(t => [t.value, t.label]));
  return Object.assign({
    type: "logarithmic", min: d.min, max: d.max,
    title: { display: true, text: title },
    afterBuildTicks: scale => { scale.ticks = ticks.map(t => ({ value: t.value, major: t.major })); },
    ticks: { autoSkip: false, maxRotation: 0, callback: v => labels.has(v) ? labels.get(v) : "" },
    grid: { color: c => c.tick && c.tick.major ? "rgba(0,0,0,0.18)" : "rgba(0,0,0,0.05)" },
  }, extra || {});
}

// ---- linear axes: Chart.js's own 1-2-5 steps, labelled with the digits the step needs, and
// as m×10ⁿ when the values are large (>= 1e4) or small (< 1e-2).
function linearLabel(v, step) {
  if (v === 0 || Math.abs(v) < step * 1e-9) return "0";
  const a = Math.abs(v);
  if (a >= 1e4 || a < 1e-2) {
    const n = Math.floor(Math.log10(a) + 1e-12);
    const m = v / Math.pow(10, n);
    const decimals = Math.max(0, Math.ceil(-Math.log10(step / Math.pow(10, n)) - 1e-9));
    const mant = trim(m.toFixed(Math.min(decimals, 12))).replace(/^-/, "\u2212");
    return (mant === "1" ? "" : mant === "\u22121" ? "\u2212" : mant + "\u00d7") + power(n);
  }
  const decimals = Math.max(0, Math.ceil(-Math.log10(step) - 1e-9));
  return trim(v.toFixed(Math.min(decimals, 15))).replace(/^-/, "\u2212");
}
function linearAxis(title, extra) {
  return Object.assign({
    type: "linear",
    title: { display: true, text: title },
    ticks: { maxRotation: 0, callback: (v, i, ticks) => {
      const step = ticks.length > 1 ? Math.abs(ticks[1].value - ticks[0].value) : Math.abs(v) || 1;
      return linearLabel(v, step);
    } },
  }, extra || {});
}

// ---- colour: viridis (matplotlib's, 16 stops, linear in between) at
// t = (log10 P̂ + 5) / 4, clamped to [0, 1]: a pressure keeps its colour in every campaign.
const VIRIDIS = ["#440154", "#481a6c", "#472f7d", "#414487", "#39568c", "#31688e", "#2a788e",
                 "#23888e", "#1f988b", "#22a884", "#35b779", "#54c568", "#7ad151", "#a5db36",
                 "#d2e21b", "#fde725"];
const PRESSURE_RANGE = [1e-5, 1e-1];
function viridis(t) {
  t = Math.min(1, Math.max(0, t));
  const x = t * (VIRIDIS.length - 1), k = Math.min(VIRIDIS.length - 2, Math.floor(x)), f = x - k;
  const rgb = s => [1, 3, 5].map(i => parseInt(s.slice(i, i + 2), 16));
  const a = rgb(VIRIDIS[k]), b = rgb(VIRIDIS[k + 1]);
  return "#" + a.map((c, i) => Math.round(c + f * (b[i] - c)).toString(16).padStart(2, "0")).join("");
}
function pressureT(p) {
  const lo = Math.log10(PRESSURE_RANGE[0]), hi = Math.log10(PRESSURE_RANGE[1]);
  return Math.min(1, Math.max(0, (Math.log10(p) - lo) / (hi - lo)));
}
function pressureColour(p) { return viridis(pressureT(p)); }
function colourBarGradient() {
  return "linear-gradient(to right, " + VIRIDIS.map((c, i) =>
    c + " " + (100 * i / (VIRIDIS.length - 1)).toFixed(2) + "%").join(", ") + ")";
}

// ---- a shaded x band or a vertical line on a chart, drawn under the data (options.plugins.gsBands:
// [{from, to, colour, label}], to === from for a line).
const bandPlugin = {
  id: "gsBands",
  beforeDatasetsDraw(chart, args, options) {
    const bands = (options && options.bands) || [];
    const x = chart.scales.x, area = chart.chartArea;
    if (!x || !area) return;
    const ctx = chart.ctx;
    for (const b of bands) {
      const a = Math.max(area.left, Math.min(area.right, x.getPixelForValue(b.from)));
      const z = Math.max(area.left, Math.min(area.right, x.getPixelForValue(b.to)));
      ctx.save();
      if (b.from === b.to) {
        ctx.strokeStyle = b.colour;
        ctx.lineWidth = 1.5;
        ctx.setLineDash([4, 3]);
        ctx.beginPath();
        ctx.moveTo(a, area.top);
        ctx.lineTo(a, area.bottom);
        ctx.stroke();
      } else {
        ctx.fillStyle = b.colour;
        ctx.fillRect(a, area.top, z - a, area.bottom - area.top);
      }
      if (b.label) {
        ctx.fillStyle = "#555";
        ctx.font = "11px " + (root.Chart ? root.Chart.defaults.font.family : "sans-serif");
        ctx.textBaseline = "top";
        ctx.textAlign = "left";
        ctx.fillText(b.label, Math.min(a, z) + 3, area.top + 3);
      }
      ctx.restore();
    }
  },
};

// ---- SVG: a CanvasRenderingContext2D stand-in that records what Chart.js draws as SVG
// elements (paths in page coordinates, arcs as polylines), measuring text with a real canvas.
function colourOf(style) {
  if (typeof style !== "string") return { colour: "#000", alpha: 1 };
  const s = style.trim();
  if (s === "transparent") return { colour: "none", alpha: 0 };
  const m = /^rgba?\(([^)]+)\)$/.exec(s);
  if (m) {
    const p = m[1].split(/[\s,/]+/).filter(Boolean);
    return { colour: "rgb(" + p.slice(0, 3).join(",") + ")", alpha: p.length > 3 ? Number(p[3]) : 1 };
  }
  return { colour: s, alpha: 1 };
}
function xml(text) {
  return String(text).replace(/&/g, "&amp;").replace(/</g, "&lt;").replace(/>/g, "&gt;").replace(/"/g, "&quot;");
}
function num(v) { return Number(v.toFixed(2)).toString(); }
// What Chart.js adds to a Path2D, to be replayed by SvgContext in its own coordinates.
class PathRecorder {
  constructor() { this.ops = []; }
}
for (const op of ["moveTo", "lineTo", "closePath", "rect", "roundRect", "arc", "arcTo", "ellipse",
                  "quadraticCurveTo", "bezierCurveTo"]) {
  PathRecorder.prototype[op] = function (...args) { this.ops.push([op, args]); };
}
class SvgContext {
  constructor(width, height, measure) {
    this.width = width; this.height = height; this.measure = measure;
    this.out = []; this.defs = []; this.stack = []; this.path = []; this.clips = 0;
    this.s = { fillStyle: "#000", strokeStyle: "#000", lineWidth: 1, font: "10px sans-serif",
               textAlign: "start", textBaseline: "alphabetic", globalAlpha: 1, lineCap: "butt",
               lineJoin: "miter", dash: [], m: [1, 0, 0, 1, 0, 0], groups: 0 };
  }
  // Properties Chart.js sets and reads.
  get fillStyle() { return this.s.fillStyle; } set fillStyle(v) { this.s.fillStyle = v; }
  get strokeStyle() { return this.s.strokeStyle; } set strokeStyle(v) { this.s.strokeStyle = v; }
  get lineWidth() { return this.s.lineWidth; } set lineWidth(v) { this.s.lineWidth = v; }
  get font() { return this.s.font; } set font(v) { this.s.font = v; }
  get textAlign() { return this.s.textAlign; } set textAlign(v) { this.s.textAlign = v; }
  get textBaseline() { return this.s.textBaseline; } set textBaseline(v) { this.s.textBaseline = v; }
  get globalAlpha() { return this.s.globalAlpha; } set globalAlpha(v) { this.s.globalAlpha = v; }
  get lineCap() { return this.s.lineCap; } set lineCap(v) { this.s.lineCap = v; }
  get lineJoin() { return this.s.lineJoin; } set lineJoin(v) { this.s.lineJoin = v; }
  get lineDashOffset() { return 0; } set lineDashOffset(v) {}
  save() { this.stack.push(Object.assign({}, this.s, { m: this.s.m.slice(), dash: this.s.dash.slice(), groups: 0 })); }
  restore() {
    for (let i = 0; i < this.s.groups; ++i) this.out.push("</g>");
    if (this.stack.length) this.s = this.stack.pop();
  }
  pt(x, y) { const m = this.s.m; return [m[0] * x + m[2] * y + m[4], m[1] * x + m[3] * y + m[5]]; }
  scaleOf() { const m = this.s.m; return Math.sqrt(Math.abs(m[0] * m[3] - m[1] * m[2])) || 1; }
  transform(a, b, c, d, e, f) {
    const m = this.s.m;
    this.s.m = [m[0] * a + m[2] * b, m[1] * a + m[3] * b, m[0] * c + m[2] * d, m[1] * c + m[3] * d,
                m[0] * e + m[2] * f + m[4], m[1] * e + m[3] * f + m[5]];
  }
  setTransform(a, b, c, d, e, f) {
    if (typeof a === "object" && a) this.s.m = [a.a, a.b, a.c, a.d, a.e, a.f];
    else this.s.m = a === undefined ? [1, 0, 0, 1, 0, 0] : [a, b, c, d, e, f];
  }
  resetTransform() { this.s.m = [1, 0, 0, 1, 0, 0]; }
  getTransform() { const m = this.s.m; return { a: m[0], b: m[1], c: m[2], d: m[3], e: m[4], f: m[5] }; }
  translate(x, y) { this.transform(1, 0, 0, 1, x, y); }
  scale(x, y) { this.transform(x, 0, 0, y, 0, 0); }
  rotate(a) { const c = Math.cos(a), s = Math.sin(a); this.transform(c, s, -s, c, 0, 0); }
  setLineDash(d) { this.s.dash = (d || []).slice(); }
  getLineDash() { return this.s.dash.slice(); }
  beginPath() { this.path = []; }
  moveTo(x, y) { const p = this.pt(x, y); this.path.push("M" + num(p[0]) + " " + num(p[1])); }
  lineTo(x, y) {
    const p = this.pt(x, y);
    this.path.push((this.path.length ? "L" : "M") + num(p[0]) + " " + num(p[1]));
  }
  closePath() { if (this.path.length) this.path.push("Z"); }
  rect(x, y, w, h) { this.moveTo(x, y); this.lineTo(x + w, y); this.lineTo(x + w, y + h); this.lineTo(x, y + h); this.closePath(); }
  roundRect(x, y, w, h) { this.rect(x, y, w, h); }
  ellipse(x, y, rx, ry, rot, a0, a1, ccw) {
    let span = a1 - a0;
    if (ccw && span > 0) span -= 2 * Math.PI;
    if (!ccw && span < 0) span += 2 * Math.PI;
    if (Math.abs(a1 - a0) >= 2 * Math.PI) span = ccw ? -2 * Math.PI : 2 * Math.PI;
    const n = Math.max(8, Math.ceil(Math.abs(span) / (2 * Math.PI) * 32));
    const c = Math.cos(rot || 0), s = Math.sin(rot || 0);
    for (let i = 0; i <= n; ++i) {
      const a = a0 + span * i / n, ex = rx * Math.cos(a), ey = ry * Math.sin(a);
      const px = x + c * ex - s * ey, py = y + s * ex + c * ey;
      if (i === 0 && this.path.length) this.lineTo(px, py); else if (i === 0) this.moveTo(px, py); else this.lineTo(px, py);
    }
  }
  arc(x, y, r, a0, a1, ccw) { this.ellipse(x, y, r, r, 0, a0, a1, ccw); }
  arcTo(x1, y1) { this.lineTo(x1, y1); }
  quadraticCurveTo(cx, cy, x, y) {
    const c = this.pt(cx, cy), p = this.pt(x, y);
    this.path.push("Q" + [c[0], c[1], p[0], p[1]].map(num).join(" "));
  }
  bezierCurveTo(ax, ay, bx, by, x, y) {
    const a = this.pt(ax, ay), b = this.pt(bx, by), p = this.pt(x, y);
    this.path.push("C" + [a[0], a[1], b[0], b[1], p[0], p[1]].map(num).join(" "));
  }
  paint(d, fill, rule) {
    if (!d) return;
    const c = colourOf(fill ? this.s.fillStyle : this.s.strokeStyle);
    if (c.colour === "none" || c.alpha * this.s.globalAlpha === 0) return;
    const alpha = c.alpha * this.s.globalAlpha;
    const a = alpha < 1 ? (fill ? ' fill-opacity="' : ' stroke-opacity="') + num(alpha) + '"' : "";
    if (fill) {
      this.out.push('<path d="' + d + '" fill="' + xml(c.colour) + '"' + a +
                    (rule === "evenodd" ? ' fill-rule="evenodd"' : "") + "/>");
    } else {
      const dash = this.s.dash.length ? ' stroke-dasharray="' + this.s.dash.map(v => num(v * this.scaleOf())).join(" ") + '"' : "";
      this.out.push('<path d="' + d + '" fill="none" stroke="' + xml(c.colour) + '"' + a +
                    ' stroke-width="' + num(this.s.lineWidth * this.scaleOf()) + '" stroke-linecap="' +
                    this.s.lineCap + '" stroke-linejoin="' + this.s.lineJoin + '"' + dash + "/>");
    }
  }
  // The path of a recorded Path2D (Chart.js strokes its lines as Path2D objects), or the current one.
  pathOf(recorded) {
    if (!(recorded instanceof PathRecorder)) return this.path.join("");
    const keep = this.path;
    this.path = [];
    for (const [op, args] of recorded.ops) this[op](...args);
    const d = this.path.join("");
    this.path = keep;
    return d;
  }
  fill(a, b) {
    const rule = typeof a === "string" ? a : b;
    this.paint(this.pathOf(a), true, rule);
  }
  stroke(recorded) { this.paint(this.pathOf(recorded), false); }
  fillRect(x, y, w, h) { const keep = this.path; this.path = []; this.rect(x, y, w, h); this.fill(); this.path = keep; }
  strokeRect(x, y, w, h) { const keep = this.path; this.path = []; this.rect(x, y, w, h); this.stroke(); this.path = keep; }
  clearRect() {}
  clip(recorded) {
    const id = "clip" + (++this.clips);
    this.defs.push('<clipPath id="' + id + '"><path d="' + this.pathOf(recorded) + '"/></clipPath>');
    this.out.push('<g clip-path="url(#' + id + ')">');
    this.s.groups += 1;
  }
  measureText(text) { this.measure.font = this.s.font; return this.measure.measureText(text); }
  fillText(text, x, y) {
    const c = colourOf(this.s.fillStyle);
    const anchor = { center: "middle", right: "end", end: "end" }[this.s.textAlign] || "start";
    const baseline = { top: "text-before-edge", hanging: "text-before-edge", middle: "central",
                       bottom: "text-after-edge" }[this.s.textBaseline] || "alphabetic";
    const m = this.s.m;
    this.out.push('<text transform="matrix(' + m.map(num).join(" ") + ')" x="' + num(x) + '" y="' + num(y) +
                  '" fill="' + xml(c.colour) + '"' + (c.alpha < 1 ? ' fill-opacity="' + num(c.alpha) + '"' : "") +
                  ' text-anchor="' + anchor + '" dominant-baseline="' + baseline + '" style="font: ' +
                  xml(this.s.font) + '">' + xml(text) + "</text>");
  }
  strokeText() {}
  drawImage() {}
  createLinearGradient() { return { addColorStop() {} }; }
  createRadialGradient() { return { addColorStop() {} }; }
  createPattern() { return null; }
  isPointInPath() { return false; }
  toSvg() {
    while (this.stack.length) this.restore();
    return '<?xml version="1.0" encoding="UTF-8"?>\n<svg xmlns="http://www.w3.org/2000/svg" width="' +
      this.width + '" height="' + this.height + '" viewBox="0 0 ' + this.width + " " + this.height +
      '">\n<defs>' + this.defs.join("") + '</defs>\n<rect width="100%" height="100%" fill="#fff"/>\n' +
      this.out.join("\n") + "\n</svg>\n";
  }
}

// The chart of `config` drawn again at width x height into an SvgContext.
function chartSvg(Chart, config, width, height) {
  const measure = document.createElement("canvas").getContext("2d");
  const ctx = new SvgContext(width, height, measure);
  const canvas = { width, height, style: {}, getContext: () => ctx, addEventListener() {},
                   removeEventListener() {}, getAttribute() { return null; }, setAttribute() {} };
  ctx.canvas = canvas;
  const data = { datasets: config.data.datasets.map(d => Object.assign({}, d, { data: d.data.map(p =>
    p && typeof p === "object" ? Object.assign({}, p) : p) })) };
  const options = Object.assign({}, config.options, { responsive: false, animation: false,
                                                      devicePixelRatio: 1, events: [] });
  // Chart.js makes `new Path2D()` for its lines at draw time: recorded while this chart draws.
  const realPath2D = root.Path2D;
  root.Path2D = PathRecorder;
  try {
    const chart = new Chart(ctx, { type: config.type, data, options, plugins: config.plugins || [],
                                   platform: Chart.BasicPlatform });
    chart.draw();
    const svg = ctx.toSvg();
    chart.destroy();
    return svg;
  } finally {
    root.Path2D = realPath2D;
  }
}

// ---- CSV: a header of column names, then the rows; text quoted where it must be.
function csvCell(v) {
  if (v === null || v === undefined || (typeof v === "number" && !isFinite(v))) return "";
  if (typeof v === "number") return String(v);
  const s = String(v);
  return /[",\n]/.test(s) ? '"' + s.replace(/"/g, '""') + '"' : s;
}
function csv(table) {
  return [table.columns, ...table.rows].map(r => r.map(csvCell).join(",")).join("\n") + "\n";
}
// Any chart's points: series, x, y and the error bar's ends.
function datasetTable(config) {
  const rows = [];
  for (const d of config.data.datasets) {
    for (const p of d.data) {
      if (!p || typeof p !== "object" || p.x === null) continue;
      rows.push([d.label, p.x, p.y, p.yMin, p.yMax]);
    }
  }
  return { columns: ["series", "x", "y", "y_low", "y_high"], rows };
}

function download(name, blob) {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = name;
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
}
// The canvas on white (a chart's background is transparent).
function pngBlob(canvas) {
  const out = document.createElement("canvas");
  out.width = canvas.width;
  out.height = canvas.height;
  const ctx = out.getContext("2d");
  ctx.fillStyle = "#fff";
  ctx.fillRect(0, 0, out.width, out.height);
  ctx.drawImage(canvas, 0, 0);
  return new Promise(resolve => out.toBlob(resolve, "image/png"));
}

root.GsPlots = { superscript, power, sci, decades, logTicks, logAxis, linearLabel, linearAxis,
                 VIRIDIS, PRESSURE_RANGE, viridis, pressureT, pressureColour, colourBarGradient,
                 bandPlugin, SvgContext, chartSvg, csv, datasetTable, download, pngBlob };
})(typeof window !== "undefined" ? window : globalThis);
