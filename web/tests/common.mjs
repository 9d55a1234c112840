// What the status page's browser tests share: a `grainsweep serve` process on a free loopback
// port, its JSON API, and Debian's Chromium driven by playwright-core, with every console error
// and uncaught exception of the page collected and a screenshot per page saved.
//
// Environment (set by tests/e2e/browser_pages.cmake): GS_BIN (grainsweep), GS_FAKE_BIN
// (grainsweep-fake), GS_EXAMPLES (examples/), GS_TEST_OUTPUT (where screenshots go),
// GS_CHROMIUM (default /usr/bin/chromium).
import { spawn } from "node:child_process";
import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import { chromium } from "playwright-core";

export const CHROMIUM = process.env.GS_CHROMIUM || "/usr/bin/chromium";
export const OUTPUT = process.env.GS_TEST_OUTPUT || path.join(os.tmpdir(), "gs-browser-output");

export function env(name) {
  const v = process.env[name];
  if (!v) throw new Error(name + " is not set (tests/e2e/browser_pages.cmake sets it)");
  return v;
}

export function tempDir(prefix) {
  return fs.mkdtempSync(path.join(os.tmpdir(), prefix + "-"));
}

export const sleep = ms => new Promise(r => setTimeout(r, ms));

// Polls `probe` (async, returns a value or null/false) until it returns something truthy.
export async function until(what, probe, timeoutMs = 60000, everyMs = 100) {
  const end = Date.now() + timeoutMs;
  let last;
  for (;;) {
    last = await probe();
    if (last) return last;
    if (Date.now() > end) throw new Error("timed out waiting for " + what);
    await sleep(everyMs);
  }
}

// `bin serve` on a port of the kernel's choosing (--port 0), read from its start-up line, and
// reached on 127.0.0.1 whatever its --bind; `token` (its --token-file's) is sent on every request.
export class Server {
  static async start(bin, dir, { workers = 2, extraEnv = {}, extraArgs = [], token = "" } = {}) {
    const s = new Server();
    s.dir = dir;
    s.token = token;
    s.stderr = "";
    s.proc = spawn(bin, ["serve", "--db", path.join(dir, "db"), "--data", path.join(dir, "data"),
                         "--workers", String(workers), "--port", "0", ...extraArgs],
                   { env: { ...process.env, ...extraEnv }, stdio: ["ignore", "ignore", "pipe"] });
    s.exited = new Promise(resolve => s.proc.on("exit", (code, signal) => resolve({ code, signal })));
    s.proc.stderr.on("data", d => { s.stderr += d.toString(); });
    const port = await until("serve's start-up line", () => {
      const m = /serve: http:\/\/[^\s/]+:(\d+)\//.exec(s.stderr);
      if (s.proc.exitCode !== null) throw new Error("serve exited: " + s.stderr);
      return m && Number(m[1]);
    }, 20000, 20);
    s.base = "http://127.0.0.1:" + port;
    return s;
  }
  url(p) { return this.base + p; }
  headers() { return this.token ? { Authorization: "Bearer " + this.token } : {}; }
  async get(p) {
    const r = await fetch(this.url(p), { headers: this.headers() });
    const body = await r.json();
    if (!r.ok) throw new Error("GET " + p + ": " + r.status + " " + JSON.stringify(body));
    return body;
  }
  async raw(p) {
    const r = await fetch(this.url(p), { headers: this.headers() });
    return { status: r.status, body: await r.json().catch(() => null) };
  }
  async post(p, body) {
    const r = await fetch(this.url(p), { method: "POST", body: body || "", headers: this.headers() });
    return { status: r.status, body: await r.json() };
  }
  async stop() {
    if (this.proc.exitCode === null) this.proc.kill("SIGTERM");
    return this.exited;
  }
}

// Chromium with one page; `errors` lists what the page logged as an error or threw.
export class Browser {
  static async launch() {
    const b = new Browser();
    b.browser = await chromium.launch({
      executablePath: CHROMIUM,
      args: ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--disable-quic"],
    });
    b.page = await b.browser.newPage({ viewport: { width: 1300, height: 1000 } });
    b.errors = [];
    b.page.on("console", m => { if (m.type() === "error") b.errors.push("console: " + m.text()); });
    b.page.on("pageerror", e => b.errors.push("uncaught: " + e.message));
    // A fetch cut short by the page's own navigation is not a failure of the server.
    b.page.on("requestfailed", r => {
      const why = r.failure() ? r.failure().errorText : "";
      if (why !== "net::ERR_ABORTED") b.errors.push("request failed: " + r.url() + " " + why);
    });
    return b;
  }
  async screenshot(name) {
    fs.mkdirSync(OUTPUT, { recursive: true });
    const file = path.join(OUTPUT, name + ".png");
    await this.page.screenshot({ path: file, fullPage: true });
    return file;
  }
  async close() { await this.browser.close(); }
}

// What a chart shows, read from the page's Chart.js instances (window.gsCharts).
export async function chartData(page, id) {
  return page.evaluate(id => {
    const c = window.gsCharts && window.gsCharts[id];
    if (!c) return null;
    const canvas = c.canvas;
    return {
      type: c.config.type,
      width: canvas.width, height: canvas.height,
      title: c.options.plugins && c.options.plugins.title ? c.options.plugins.title.text : "",
      datasets: c.data.datasets.map(d => ({ label: d.label, data: d.data })),
    };
  }, id);
}

// How many pixels of the canvas are not blank: it was drawn on.
export async function inkedPixels(page, canvasId) {
  return page.evaluate(id => {
    const canvas = document.getElementById(id);
    const ctx = canvas.getContext("2d");
    const px = ctx.getImageData(0, 0, canvas.width, canvas.height).data;
    let n = 0;
    for (let i = 3; i < px.length; i += 4) if (px[i] > 0) ++n;
    return n;
  }, canvasId);
}

// The page's own number format (index.html fmt()).
export function fmt(v, digits) {
  return Number(v.toPrecision(digits || 3)).toString();
}

export function near(a, b, rel = 1e-12) {
  return Math.abs(a - b) <= rel * Math.max(Math.abs(a), Math.abs(b), 1e-300);
}

// web/plots.js (a plain script that sets globalThis.GsPlots), for the page's own formats.
import "../plots.js";
export const GsPlots = globalThis.GsPlots;
