// The campaign view as a physicist reads it, against `grainsweep-fake serve` with quick.json (5
// pressures x 14 amplitudes): while the grid fills, the group says how many pressures it waits
// for and shows no panel without data; log axes tick at whole decades with 10ⁿ labels; every
// pressure has its viridis colour of log10 P̂ in [1e-5, 1e-1], kept after `extend`; the fitting
// window and excluded points are marked; S(β) is drawn around the fitted exponents; each plot
// downloads as SVG, PNG and CSV; the jobs table shows G′ and G″. No console error on the way.
import assert from "node:assert/strict";
import fs from "node:fs";
import path from "node:path";
import { test } from "node:test";

import { Browser, CHROMIUM, GsPlots, Server, chartData, env, fmt, near, tempDir, until }
  from "./common.mjs";

const skip = fs.existsSync(CHROMIUM) ? false
  : CHROMIUM + " is not installed (scripts/setup.sh installs chromium)";

// viridis as matplotlib tabulates it at 16 points, and the agreed key: t = (log10 P̂ + 5) / 4.
const STOPS = ["#440154", "#481a6c", "#472f7d", "#414487", "#39568c", "#31688e", "#2a788e", "#23888e",
               "#1f988b", "#22a884", "#35b779", "#54c568", "#7ad151", "#a5db36", "#d2e21b", "#fde725"];
function expectedColour(p) {
  const t = Math.min(1, Math.max(0, (Math.log10(p) + 5) / 4));
  const x = t * 15, k = Math.min(14, Math.floor(x)), f = x - k;
  const rgb = s => [1, 3, 5].map(i => parseInt(s.slice(i, i + 2), 16));
  const a = rgb(STOPS[k]), b = rgb(STOPS[k + 1]);
  return "#" + a.map((c, i) => Math.round(c + f * (b[i] - c)).toString(16).padStart(2, "0")).join("");
}
const DECADE_LABEL = /^((2|5)×)?10⁻?[⁰¹²³⁴⁵⁶⁷⁸⁹]+$/;

// The panels of the groups: which are shown, and what their charts hold.
async function panels(page) {
  return page.evaluate(() => [...document.querySelectorAll("#groups .panel")].map(p => {
    const id = p.id.replace(/-panel$/, "");
    const c = window.gsCharts[id];
    return { id, hidden: p.hidden, points: c ? c.data.datasets.reduce((n, d) => n + d.data.length, 0) : -1 };
  }));
}
// An axis as drawn: bounds and the labels of its ticks.
async function scale(page, id, axis) {
  return page.evaluate(([id, axis]) => {
    const s = window.gsCharts[id].scales[axis];
    return { type: s.type, min: s.min, max: s.max, labels: s.ticks.map(t => t.label).filter(l => l !== "") };
  }, [id, axis]);
}
async function downloaded(page, selector) {
  const [d] = await Promise.all([page.waitForEvent("download", { timeout: 20000 }), page.click(selector)]);
  const file = await d.path();
  return { name: d.suggestedFilename(), bytes: fs.readFileSync(file) };
}

test("BrowserPages.PhysicistReadsGridFillingLogAxesColoursWindowsQualityDownloads", { skip, timeout: 300000 }, async () => {
  const dir = tempDir("gs-browser-physicist");
  const server = await Server.start(env("GS_FAKE_BIN"), dir,
                                    { workers: 2, extraEnv: { GRAINSWEEP_FAKE_RUNNER_MS: "400" } });
  const browser = await Browser.launch();
  const page = browser.page;
  try {
    const specText = fs.readFileSync(path.join(env("GS_EXAMPLES"), "quick.json"), "utf8");
    const posted = await server.post("/api/campaigns", specText);
    assert.equal(posted.status, 201, JSON.stringify(posted.body));
    const id = posted.body.id;
    await page.goto(server.url("/#campaign=" + id));

    // While the grid fills: "waiting for k of 5 pressures" (not amber, no "cannot fit"), and
    // every panel shown has points; the others are hidden and named in the note.
    let waitingSeen = 0, hiddenSeen = 0;
    await until("the campaign done", async () => {
      const state = await page.locator("#g0-state").count() ? await page.locator("#g0-state").innerText() : "";
      if (state.startsWith("waiting for")) {
        const m = /^waiting for (\d) of 5 pressures/.exec(state);
        assert.ok(m, state);
        assert.equal(await page.locator("#g0-state").getAttribute("class"), "waiting");
        ++waitingSeen;
      }
      assert.doesNotMatch(state, /cannot fit/);
      for (const p of await panels(page)) {
        if (p.hidden) ++hiddenSeen;
        else assert.ok(p.points > 0, "an empty panel is shown: " + p.id);
      }
      if (hiddenSeen && (await page.locator("#g0-note").count())) {
        const note = await page.locator("#g0-note").innerText();
        if ((await panels(page)).some(p => p.hidden)) assert.match(note, /Appear later: /);
      }
      return (await server.get("/api/campaigns/" + id)).state === "done";
    }, 120000, 250);
    assert.ok(waitingSeen > 0, "the page never said it was waiting for pressures");
    // The API's counts behind that line.
    const fits = await until("final fits", async () => {
      const f = await server.get("/api/campaigns/" + id + "/fits");
      return f.length === 1 && f[0].status === "final" ? f : null;
    }, 30000);
    const f = fits[0];
    assert.equal(f.pressures_total, 5);
    assert.equal(f.pressures_finished, 5);
    await until("the page showing the final fit", async () =>
      (await page.locator("#g0-state").innerText()) === "final fit");
    const results = (await server.get("/api/campaigns/" + id + "/results")).results;
    const pressures = [...new Set(results.map(r => r.params.pressure_hat))].sort((a, b) => a - b);
    for (const p of await panels(page)) assert.ok(!p.hidden && p.points > 0, JSON.stringify(p));

    // Log axes: whole decades, labels 10ⁿ only, every point inside (the plateau under the top).
    for (const chart of ["g0-storage", "g0-loss", "g0-collapse-storage", "g0-collapse-loss"]) {
      const data = (await chartData(page, chart)).datasets.flatMap(d => d.data);
      for (const axis of ["x", "y"]) {
        const s = await scale(page, chart, axis);
        assert.equal(s.type, "logarithmic");
        for (const bound of [s.min, s.max]) {
          assert.ok(near(Math.log10(bound), Math.round(Math.log10(bound)), 1e-9), chart + " " + axis + " bound " + bound);
        }
        assert.ok(s.labels.length >= 2, chart + " " + axis + " " + s.labels);
        for (const l of s.labels) assert.match(l, DECADE_LABEL, chart + " " + axis);
        for (const p of data) assert.ok(p[axis] >= s.min && p[axis] <= s.max, `${chart} ${axis} ${p[axis]}`);
      }
    }
    // Linear axes: distinct labels without trailing zeros.
    for (const [chart, axis] of [["g0-gres", "y"], ["g0-gres", "x"], ["g0-quality", "x"]]) {
      const s = await scale(page, chart, axis);
      assert.equal(new Set(s.labels).size, s.labels.length, s.labels.join(" "));
      for (const l of s.labels) assert.doesNotMatch(l, /\.\d*0$|^\d{5,}$/, chart + " " + l);
    }
    // Numbers in text: no long runs of digits (particle-steps as 3.94×10⁹).
    assert.doesNotMatch(await page.locator("#estimate").innerText(), /\d{6,}/);

    // One colour per pressure, viridis of log10 P̂ over [1e-5, 1e-1], in every per-pressure plot.
    for (const chart of ["g0-storage", "g0-loss", "g0-collapse-storage", "g0-collapse-loss"]) {
      const colours = await page.evaluate(id => window.gsCharts[id].data.datasets.map(d => d.borderColor), chart);
      assert.deepEqual(colours.slice(0, pressures.length), pressures.map(expectedColour), chart);
    }
    const ramp = await page.locator("#groups .colourbar .ramp").first().getAttribute("style");
    assert.ok(ramp.includes("rgb(68, 1, 84)") || ramp.includes("#440154"), ramp);

    // The fitting window: filled points are those of the API's window, hollow the others.
    for (const [chart, key] of [["g0-collapse-storage", "beta_prime"], ["g0-storage", "beta_prime"],
                                ["g0-collapse-loss", "beta_double_prime"], ["g0-loss", "beta_double_prime"]]) {
      const fills = await page.evaluate(id => window.gsCharts[id].data.datasets.map(d => d.pointBackgroundColor), chart);
      let filled = 0, hollow = 0;
      pressures.forEach((p, i) => {
        const w = f[key].window.find(e => near(e.pressure_hat, p));
        const rows = results.filter(r => r.params.pressure_hat === p).sort((a, b) => a.params.gamma0_eff - b.params.gamma0_eff);
        rows.forEach((r, k) => {
          const g = r.params.gamma0_eff;
          const inside = Boolean(w) && g >= w.gamma0_from * (1 - 1e-9) && g <= w.gamma0_to * (1 + 1e-9);
          assert.equal(fills[i][k] !== "#fff", inside, `${chart} P=${p} gamma0=${g}`);
          inside ? ++filled : ++hollow;
        });
      });
      assert.ok(filled > 0 && hollow > 0, `${chart}: ${filled} filled, ${hollow} hollow`);
    }
    // The G'_res plateau is shaded up to plateau_x_max.
    const bands = await page.evaluate(() => window.gsCharts["g0-storage"].options.plugins.gsBands.bands);
    assert.equal(bands.length, 1);
    assert.equal(bands[0].to, f.g_res.plateau_x_max);

    // S(beta) around each fitted exponent, with the fitted value marked.
    const quality = await chartData(page, "g0-quality");
    assert.equal(quality.datasets.length, 2);
    for (const [k, key] of [[0, "beta_prime"], [1, "beta_double_prime"]]) {
      const qc = f[key].quality_curve;
      const expected = qc.beta.map((b, i) => ({ x: b, y: qc.s[i] })).filter(p => typeof p.y === "number" && p.y > 0);
      assert.deepEqual(quality.datasets[k].data, expected);
      assert.ok(quality.datasets[k].label.includes("minimum at " + fmt(f[key].value)), quality.datasets[k].label);
      assert.ok(qc.beta[0] < f[key].value && qc.beta[qc.beta.length - 1] > f[key].value);
    }
    const marks = await page.evaluate(() => window.gsCharts["g0-quality"].options.plugins.gsBands.bands);
    for (const key of ["beta_prime", "beta_double_prime"]) {
      assert.ok(marks.some(b => b.from === f[key].value && b.to === f[key].value), key);
      assert.ok(marks.some(b => near(b.from, f[key].value - f[key].error) && near(b.to, f[key].value + f[key].error)), key);
    }

    // Downloads of a plot: SVG with its tick labels and points, PNG, and its data as CSV.
    const svg = await downloaded(page, '#g0-storage-panel a[data-download="svg"]');
    assert.equal(svg.name, `campaign-${id}-g0-storage.svg`);
    const svgText = svg.bytes.toString("utf8");
    assert.match(svgText, /^<\?xml[^>]*>\n<svg xmlns="http:\/\/www.w3.org\/2000\/svg"/);
    assert.ok(svgText.includes(">10⁻²</text>") && svgText.includes(">G′ against γ₀/P̂</text>"), "tick labels and title in the SVG");
    assert.ok((svgText.match(/<path /g) || []).length > results.length, "the points are paths");
    assert.ok(svgText.includes('stroke="' + expectedColour(pressures[0]) + '"'), "the first pressure's colour");
    const png = await downloaded(page, '#g0-storage-panel a[data-download="png"]');
    assert.equal(png.name, `campaign-${id}-g0-storage.png`);
    assert.deepEqual([...png.bytes.subarray(0, 8)], [0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a]);
    assert.ok(png.bytes.length > 5000, "PNG of " + png.bytes.length + " bytes");
    const csv = (await downloaded(page, '#g0-storage-panel a[data-download="csv"]')).bytes.toString("utf8").trim().split("\n");
    assert.equal(csv[0], "pressure_hat,gamma0_eff,gamma0_over_pressure,storage_modulus,error,in_fit_window,job_ids");
    assert.equal(csv.length - 1, results.length);
    for (const line of csv.slice(1)) {
      const [p, g, x, v, , , job] = line.split(",");
      const r = results.find(r => String(r.job_id) === job);
      assert.ok(r, line);
      assert.equal(Number(p), r.params.pressure_hat);
      assert.equal(Number(g), r.params.gamma0_eff);
      assert.ok(near(Number(x), r.params.gamma0_eff / r.params.pressure_hat));
      assert.equal(Number(v), r.storage_modulus);
    }
    const qcsv = (await downloaded(page, '#g0-quality-panel a[data-download="csv"]')).bytes.toString("utf8").trim().split("\n");
    assert.equal(qcsv[0], "exponent,beta,S,terms");
    assert.equal(qcsv.length - 1, f.beta_prime.quality_curve.beta.length + f.beta_double_prime.quality_curve.beta.length);
    const qsvg = (await downloaded(page, '#g0-quality-panel a[data-download="svg"]')).bytes.toString("utf8");
    assert.ok(qsvg.includes("stroke-dasharray"), "the fitted exponent's dashed line in the SVG");

    // G' and G'' in the jobs table, as the API gives them.
    const headers = await page.locator("#jobs thead th").allInnerTexts();
    const gp = headers.indexOf("G′"), gpp = headers.indexOf("G″");
    assert.ok(gp > 0 && gpp === gp + 1, headers.join("|"));
    const rows = await page.locator("#jobs tbody tr").evaluateAll(trs =>
      trs.map(tr => ({ id: Number(tr.dataset.job), cells: [...tr.children].map(td => td.innerText) })));
    let shown = 0;
    for (const row of rows) {
      const r = results.find(x => x.job_id === row.id);
      if (!r) { assert.equal(row.cells[gp], "", "a job without a result shows no G′"); continue; }
      assert.equal(row.cells[gp], GsPlots.sci(r.storage_modulus, 4));
      assert.equal(row.cells[gpp], GsPlots.sci(r.loss_modulus, 4));
      ++shown;
    }
    assert.ok(shown > 0, "no job row with G′");
    await browser.screenshot("physicist-done");

    // Excluded points (a modulus <= 0 has no logarithm): the page marks them as × at the bottom
    // of the plot and names them. The fake runner's moduli are all positive, so the fit's answer
    // is given one such point on its way to the page.
    const victim = results.find(r => r.params.pressure_hat === pressures[2]);
    await page.route("**/api/campaigns/" + id + "/fits", async route => {
      const response = await route.fetch();
      const body = await response.json();
      body[0].excluded_points = [{ job_id: String(victim.job_id), pressure_hat: victim.params.pressure_hat,
                                   gamma0_eff: victim.params.gamma0_eff, seed: 1, reason: "loss_modulus is not positive" }];
      await route.fulfill({ response, json: body });
    });
    await page.reload();
    const marked = await until("the excluded point drawn", async () => {
      const c = await chartData(page, "g0-loss");
      return c && c.datasets.find(d => d.label.startsWith("excluded")) || null;
    });
    const lossY = await scale(page, "g0-loss", "y");
    assert.deepEqual(marked.data, [{ x: victim.params.gamma0_eff / victim.params.pressure_hat, y: lossY.min }]);
    assert.equal((await chartData(page, "g0-storage")).datasets.filter(d => d.label.startsWith("excluded")).length, 0);
    assert.match(await page.locator("#g0-note").innerText(),
                 new RegExp("Excluded from the fit .*job " + victim.job_id + " .*loss_modulus is not positive"));
    await browser.screenshot("physicist-excluded");
    await page.unroute("**/api/campaigns/" + id + "/fits");

    // After extend adds a pressure, each pressure keeps its colour (keyed to P̂, not to an index).
    const spec = JSON.parse(specText);
    spec.grid.pressure_hat = [1e-4, ...spec.grid.pressure_hat];
    const extended = await server.post("/api/campaigns/" + id + "/extend", JSON.stringify(spec));
    assert.equal(extended.status, 200, JSON.stringify(extended.body));
    await page.reload();
    await until("the new pressure drawn", async () => {
      const c = await chartData(page, "g0-storage");
      return c && c.datasets.some(d => d.label === "P̂ = " + GsPlots.sci(1e-4));
    }, 120000);
    const after = await page.evaluate(() => window.gsCharts["g0-storage"].data.datasets.map(d => [d.label, d.borderColor]));
    for (const [label, colour] of after) {
      const p = label === "P̂ = " + GsPlots.sci(1e-4) ? 1e-4 : pressures.find(q => label === "P̂ = " + GsPlots.sci(q));
      assert.ok(p !== undefined, label);
      assert.equal(colour, expectedColour(p), label);
    }
    assert.deepEqual(browser.errors, []);
  } finally {
    await browser.close();
    const exit = await server.stop();
    fs.rmSync(dir, { recursive: true, force: true });
    assert.equal(exit.code, 0, server.stderr);
  }
});
