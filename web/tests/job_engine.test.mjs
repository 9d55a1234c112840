// The job view of real engine output: a tiny campaign (64 grains, one pressure, two amplitudes,
// 1 + 2 cycles at Ω̂/2π = 1e-2; a few seconds) run by the shipped `grainsweep serve`. A user
// opens the campaign, clicks a shear job and sees its Lissajous loop, its moduli per cycle and
// the packing with its force chains; the numbers drawn are those of the API and of the job's
// result, and the loop itself gives back the per-cycle G′ and G″ (σ̃ at Ωt = π/2 and the larger
// of Ωt = 0, π, over γ₀). A job.h5 whose bytes no longer match its recorded SHA-256 is refused.
import assert from "node:assert/strict";
import fs from "node:fs";
import path from "node:path";
import { test } from "node:test";

import { Browser, CHROMIUM, Server, chartData, env, fmt, inkedPixels, near, tempDir, until }
  from "./common.mjs";

const skip = fs.existsSync(CHROMIUM) ? false
  : CHROMIUM + " is not installed (scripts/setup.sh installs chromium)";

const SPEC = JSON.stringify({
  name: "tiny-engine",
  grid: { pressure_hat: [2e-3], gamma0_eff: [2e-4, 2e-3], omega_hat_over_2pi: [1e-2], mu: [1.0] },
  system: { N: 64, seeds: [1] },
  protocol: { cycles_discard: 1, cycles_average: 2 },
});

const visible = (page, sel) => page.locator(sel).isVisible();

test("BrowserPages.JobViewLoopCyclesAndForceChainsWithRealEngine", { skip, timeout: 300000 }, async () => {
  const dir = tempDir("gs-browser-engine");
  const server = await Server.start(env("GS_BIN"), dir, { workers: 2 });
  const browser = await Browser.launch();
  const page = browser.page;
  try {
    const posted = await server.post("/api/campaigns", SPEC);
    assert.equal(posted.status, 201, JSON.stringify(posted.body));
    const id = posted.body.id;
    await until("the engine campaign done", async () => {
      const s = await server.get("/api/campaigns/" + id);
      if (s.state === "failed") throw new Error("the campaign failed: " + JSON.stringify(s));
      return s.state === "done";
    }, 240000, 200);

    await page.goto(server.url("/#campaign=" + id));
    await until("the job rows", async () => (await page.locator("#jobs tr[data-job]").count()) === 3);
    await until("the G' plot", async () => {
      const c = await chartData(page, "g0-storage");
      return c && c.datasets.length === 1 && c.datasets[0].data.length === 2;
    });
    await browser.screenshot("campaign-engine");

    const results = (await server.get("/api/campaigns/" + id + "/results")).results;
    const target = results.reduce((a, b) => (a.params.gamma0_eff > b.params.gamma0_eff ? a : b));
    const jobId = target.job_id;
    await page.click(`#jobs tr[data-job="${jobId}"]`);
    await until("the job view with its three plots", async () =>
      (await visible(page, "#job-view")) && (await visible(page, "#job-plots")) &&
      (await chartData(page, "chart-snapshot")) !== null);
    assert.equal(await page.locator("#job-title").innerText(), `Job ${jobId} — shear, done`);

    // The loop: each averaged cycle and their mean, as the API reads them from job.h5.
    const loop = await server.get(`/api/jobs/${jobId}/loop`);
    const s = loop.samples_per_cycle;
    assert.equal(loop.cycles.length, 2);
    const chartLoop = await chartData(page, "chart-loop");
    assert.equal(chartLoop.datasets.length, 3);
    loop.cycles.forEach((c, k) => {
      assert.equal(chartLoop.datasets[k].data.length, s);
      assert.deepEqual(chartLoop.datasets[k].data.map(p => p.y), c.sigma_tilde);
      assert.deepEqual(chartLoop.datasets[k].data.map(p => p.x), c.gamma);
    });
    assert.deepEqual(chartLoop.datasets[2].data.map(p => p.y), loop.mean_cycle.sigma_tilde);
    assert.ok(await inkedPixels(page, "chart-loop") > 2000, "the loop canvas is blank");
    // The loop is the one the moduli were read from: G' = σ̃(π/2)/γ₀, G'' = max(σ̃(0), σ̃(π))/γ₀.
    const perCycle = target.result.per_cycle;
    const g0 = target.params.gamma0_eff;
    loop.cycles.forEach((c, k) => {
      assert.ok(near(c.gamma[s / 4], g0, 1e-9), "γ(π/2) = γ₀");
      assert.ok(near(c.sigma_tilde[s / 4] / g0, perCycle.storage_modulus[k], 1e-9), "G′ of cycle " + k);
      assert.ok(near(Math.max(c.sigma_tilde[0], c.sigma_tilde[s / 2]) / g0, perCycle.loss_modulus[k], 1e-9),
                "G″ of cycle " + k);
    });

    // Per-cycle G' and G'': the job's result, with its mean and error in the legend.
    const cycles = await chartData(page, "chart-cycles");
    assert.deepEqual(cycles.datasets[0].data.map(p => p.y), perCycle.storage_modulus);
    assert.deepEqual(cycles.datasets[1].data.map(p => p.y), perCycle.loss_modulus);
    assert.equal(cycles.datasets[0].label,
                 "G′ = " + fmt(target.storage_modulus) + " ± " + fmt(target.result.storage_modulus_err, 2));
    assert.equal(cycles.datasets[1].label,
                 "G″ = " + fmt(target.loss_modulus) + " ± " + fmt(target.result.loss_modulus_err, 2));

    // The packing: every grain, and a line per contact whose width grows with |f_n|.
    const snap0 = await server.get(`/api/jobs/${jobId}/snapshot?index=0`);
    assert.equal(snap0.count, 4);
    assert.equal(snap0.N, 64);
    const chartSnap = await chartData(page, "chart-snapshot");
    assert.equal(chartSnap.datasets[0].data.length, 64);
    assert.equal(chartSnap.datasets[1].data.length, 3 * snap0.contacts.fn.length);
    assert.ok(snap0.contacts.fn.length > 64, "a jammed packing has more contacts than grains");
    assert.ok(await inkedPixels(page, "chart-snapshot") > 20000, "the snapshot canvas is nearly blank");
    const widths = await page.evaluate(() => {
      const c = window.gsCharts["chart-snapshot"];
      const seg = c.data.datasets[1].segment.borderWidth;
      return c.data.datasets[1].data.map((_, i) => i).filter(i => i % 3 === 0)
        .map(i => seg({ p0DataIndex: i, chart: c }));
    });
    const fn = snap0.contacts.fn.map(Math.abs);
    const strongest = fn.indexOf(Math.max(...fn)), weakest = fn.indexOf(Math.min(...fn));
    assert.ok(widths[strongest] > 3 * widths[weakest], `widths ${widths[strongest]} vs ${widths[weakest]}`);
    assert.equal(await page.locator("#snapshot-caption").innerText(),
                 `64 grains, ${snap0.contacts.fn.length} contacts, max |fₙ| = ${fmt(snap0.fn_max)} kₙd₀; line width ∝ |fₙ|`);
    // Another phase of the last cycle.
    const snap2 = await server.get(`/api/jobs/${jobId}/snapshot?index=2`);
    await page.selectOption("#snapshot-index", "2");
    await until("snapshot 2 drawn", async () => {
      const c = await chartData(page, "chart-snapshot");
      return c.datasets[1].data.length === 3 * snap2.contacts.fn.length &&
        near(c.datasets[0].data[0].x, snap2.grains.x[0]);
    });

    // Events and files, as the API lists them.
    const job = await server.get("/api/jobs/" + jobId);
    assert.equal(await page.locator("#job-events tbody tr").count(), job.events.length);
    assert.equal(await page.locator("#job-error").innerText(), "");
    const files = (await server.get(`/api/jobs/${jobId}/files`)).files;
    assert.deepEqual(files.map(f => f.name), ["job.h5", "manifest", "result.json"]);
    const shown = await page.locator("#job-files tbody").innerText();
    for (const f of files) assert.ok(shown.includes(f.sha256), f.name + " not shown");
    await browser.screenshot("job-engine");

    // The other shear job, the preparation, and the first job again: each view shows its own.
    const openJob = async jid => {
      await page.click("#back");
      await until("the campaign view", async () => await visible(page, "#detail"));
      await page.click(`#jobs tr[data-job="${jid}"]`);
      await until("job " + jid, async () => (await page.locator("#job-title").innerText()).startsWith(`Job ${jid} —`));
    };
    const other = results.find(r => r.job_id !== jobId);
    await openJob(other.job_id);
    await until("the other job's loop", async () =>
      (await chartData(page, "chart-loop")).title.includes("γ₀ = " + fmt(other.params.gamma0_eff)));
    const prepJob = (await server.get(`/api/campaigns/${id}/jobs`)).jobs.find(j => j.kind === "prep");
    await openJob(prepJob.id);
    assert.equal(await visible(page, "#job-plots"), false);
    assert.match(await page.locator("#job-plots-note").innerText(), /^a preparation/);
    await openJob(jobId);
    await until("the first job's plots again", async () => (await visible(page, "#job-plots")) &&
      (await chartData(page, "chart-loop")).title.includes("γ₀ = " + fmt(g0)));

    // A job.h5 that does not match its recorded checksum is refused, not drawn.
    const h5 = path.join(dir, "data", files[0].path);
    const bytes = fs.readFileSync(h5);
    const flipped = Buffer.from(bytes);
    flipped[flipped.length >> 1] ^= 0x40;
    fs.writeFileSync(h5, flipped);
    for (const route of ["loop", "snapshot"]) {
      const r = await server.raw(`/api/jobs/${jobId}/${route}`);
      assert.equal(r.status, 409, JSON.stringify(r.body));
      assert.match(r.body.error, /does not match the checksum recorded/);
    }
    fs.writeFileSync(h5, bytes);
    assert.equal((await server.raw(`/api/jobs/${jobId}/loop`)).status, 200);
    // A preparation has no job.h5: the route says so.
    const none = await server.raw(`/api/jobs/${prepJob.id}/loop`);
    assert.equal(none.status, 404);
    assert.match(none.body.error, /has no recorded job\.h5/);

    assert.deepEqual(browser.errors, []);
  } finally {
    await browser.close();
    const exit = await server.stop();
    fs.rmSync(dir, { recursive: true, force: true });
    assert.equal(exit.code, 0, server.stderr);
  }
});
