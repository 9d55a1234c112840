// The campaign view as a user drives it, against `grainsweep-fake serve` (the fake job runner:
// many quick jobs with smooth moduli): the plots fill while the campaign runs, Cancel and Resume
// are offered only where they apply and change the API's state, the finished campaign's plots
// and fit table show the API's numbers, and a job row leads to the job view and back. No
// console error, uncaught exception or failed request on the way; a screenshot of each page.
import assert from "node:assert/strict";
import fs from "node:fs";
import path from "node:path";
import { test } from "node:test";

import { Browser, CHROMIUM, GsPlots, Server, chartData, env, fmt, inkedPixels, near, tempDir, until }
  from "./common.mjs";

const skip = fs.existsSync(CHROMIUM) ? false
  : CHROMIUM + " is not installed (scripts/setup.sh installs chromium)";

const visible = (page, sel) => page.locator(sel).isVisible();

test("BrowserPages.CampaignViewPlotsCancelResumeWithFakeRunner", { skip, timeout: 240000 }, async () => {
  const dir = tempDir("gs-browser-fake");
  // 400 ms per job on 2 workers: the 75 jobs of quick.json take about 15 s, time enough to
  // watch the plots fill and to cancel in the middle.
  const server = await Server.start(env("GS_FAKE_BIN"), dir,
                                    { workers: 2, extraEnv: { GRAINSWEEP_FAKE_RUNNER_MS: "400" } });
  const browser = await Browser.launch();
  const page = browser.page;
  try {
    const spec = fs.readFileSync(path.join(env("GS_EXAMPLES"), "quick.json"), "utf8");
    const posted = await server.post("/api/campaigns", spec);
    assert.equal(posted.status, 201, JSON.stringify(posted.body));
    const id = posted.body.id;
    await page.goto(server.url("/#campaign=" + id));

    // Live: G' is drawn from the first results on, while the campaign still runs.
    const early = await until("points in the G' plot", async () => {
      const c = await chartData(page, "g0-storage");
      return c && c.datasets.some(d => d.data.length > 0) ? c : null;
    });
    const running = await server.get("/api/campaigns/" + id);
    assert.notEqual(running.state, "done", "the campaign finished before it could be watched");
    const drawn = early.datasets.reduce((n, d) => n + d.data.length, 0);
    const resultsNow = (await server.get("/api/campaigns/" + id + "/results")).results.length;
    assert.ok(drawn > 0 && drawn <= resultsNow, `drawn ${drawn}, results ${resultsNow}`);
    assert.ok(await inkedPixels(page, "g0-storage") > 2000, "the G' canvas is blank");
    for (const k of ["loss", "collapse-storage", "collapse-loss", "gres"]) {
      assert.ok(await page.locator("#g0-" + k).count() === 1, "no canvas g0-" + k);
    }
    assert.match(await page.locator("#g0-state").innerText(), /^(waiting for \d of 5 pressures|provisional fit)/);

    // While jobs are pending or running, Cancel is offered and Resume is not.
    await until("Cancel offered", async () => await visible(page, "#cancel"));
    assert.equal(await visible(page, "#resume"), false, "Resume offered on a running campaign");
    await browser.screenshot("campaign-fake-running");

    await page.click("#cancel");
    const cancelled = await until("the API to report the campaign cancelled", async () => {
      const s = await server.get("/api/campaigns/" + id);
      return s.state === "cancelled" && s.jobs.running === 0 && s.jobs.pending === 0 ? s : null;
    });
    assert.ok(cancelled.jobs.cancelled > 0, JSON.stringify(cancelled));
    await until("Resume offered instead of Cancel", async () =>
      (await visible(page, "#resume")) && !(await visible(page, "#cancel")));
    assert.match(await page.locator("#detail-title").innerText(), /\(cancelled, /);
    await browser.screenshot("campaign-fake-cancelled");

    await page.click("#resume");
    const resumed = await until("the API to report the campaign resumed", async () => {
      const s = await server.get("/api/campaigns/" + id);
      return s.state !== "cancelled" && s.jobs.cancelled === 0 ? s : null;
    });
    assert.ok(resumed.jobs.pending + resumed.jobs.running + resumed.jobs.done === resumed.jobs.total);

    // Done, and every group's fit final: the page says so and shows the API's numbers.
    await until("the campaign done", async () =>
      (await server.get("/api/campaigns/" + id)).state === "done", 120000);
    const fits = await until("final fits", async () => {
      const f = await server.get("/api/campaigns/" + id + "/fits");
      return f.length > 0 && f.every(g => g.status === "final") ? f : null;
    }, 30000);
    assert.equal(fits.length, 1, "quick.json has one fit group");
    await until("the page showing the final fit", async () =>
      (await page.locator("#g0-state").innerText()) === "final fit");
    await until("no button on a campaign done without failures", async () =>
      !(await visible(page, "#cancel")) && !(await visible(page, "#resume")));
    const f = fits[0];
    const results = (await server.get("/api/campaigns/" + id + "/results")).results;
    const pressures = [...new Set(results.map(r => r.params.pressure_hat))].sort((a, b) => a - b);
    assert.equal(pressures.length, 5);

    // G' and G'' against gamma0/P: one dataset per pressure, each point a result of the API.
    for (const [chart, key] of [["g0-storage", "storage_modulus"], ["g0-loss", "loss_modulus"]]) {
      const c = await chartData(page, chart);
      assert.equal(c.type, "scatterWithErrorBars");
      assert.deepEqual(c.datasets.map(d => d.label), pressures.map(p => "P̂ = " + GsPlots.sci(p)));
      c.datasets.forEach((d, i) => {
        const rows = results.filter(r => r.params.pressure_hat === pressures[i])
          .sort((a, b) => a.params.gamma0_eff - b.params.gamma0_eff);
        assert.equal(d.data.length, rows.length, chart + " " + d.label);
        d.data.forEach((p, k) => {
          assert.ok(near(p.x, rows[k].params.gamma0_eff / pressures[i]), `${chart} x ${p.x}`);
          assert.ok(near(p.y, rows[k][key]), `${chart} y ${p.y} vs ${rows[k][key]}`);
        });
      });
    }
    // The collapses at the fitted exponents, scaled by each pressure's G'_res.
    const plateau = new Map(f.g_res.plateaus.map(p => [p.pressure_hat, p.value]));
    for (const [chart, key, q, sym] of [["g0-collapse-storage", "beta_prime", "storage_modulus", "β′"],
                                        ["g0-collapse-loss", "beta_double_prime", "loss_modulus", "β″"]]) {
      const c = await chartData(page, chart);
      const beta = f[key].value;
      assert.ok(c.title.includes(sym + " = " + fmt(beta)), c.title);
      assert.ok(!c.title.includes("provisional"), c.title);
      const first = results.filter(r => r.params.pressure_hat === pressures[0])
        .sort((a, b) => a.params.gamma0_eff - b.params.gamma0_eff);
      c.datasets[0].data.forEach((p, k) => {
        assert.ok(near(p.x, first[k].params.gamma0_eff / Math.pow(pressures[0], beta)), chart + " x");
        assert.ok(near(p.y, first[k][q] / plateau.get(pressures[0])), chart + " y");
      });
    }
    // G'_res against sqrt(P), with the fitted line through G'_mu at P = 0.
    const gres = await chartData(page, "g0-gres");
    assert.deepEqual(gres.datasets[0].data.map(p => p.y), f.g_res.plateaus.map(p => p.value));
    assert.ok(near(gres.datasets[0].data[0].x, Math.sqrt(f.g_res.plateaus[0].pressure_hat)));
    assert.deepEqual(gres.datasets[1].data[0], { x: 0, y: f.g_res.offset.value });
    const end = gres.datasets[1].data[1];
    assert.ok(near(end.y, f.g_res.offset.value + f.g_res.sqrt_coeff.value * end.x));

    // The fit table: values with their errors, as the API gives them, and a legend.
    const row = await page.locator("#fits tbody tr").first().innerText();
    for (const e of [f.beta_prime, f.beta_double_prime, f.g_res.offset, f.g_res.sqrt_coeff]) {
      assert.ok(row.includes(fmt(e.value) + " ± " + fmt(e.error, 2)), `${JSON.stringify(e)} in ${row}`);
    }
    assert.ok(row.includes("final"), row);
    assert.equal(await page.locator("#fit-legend dt").count(), 6);
    await browser.screenshot("campaign-fake-done");

    // A job row leads to the job view: its state, events and what it has to show; then back.
    const jobs = (await server.get("/api/campaigns/" + id + "/jobs?limit=50")).jobs;
    const shear = jobs.find(j => j.kind === "shear");
    await page.click(`#jobs tr[data-job="${shear.id}"]`);
    await until("the job view", async () =>
      (await visible(page, "#job-view")) &&
      (await page.locator("#job-title").innerText()) === `Job ${shear.id} — shear, done`);
    assert.equal(await visible(page, "#detail"), false);
    assert.match(page.url(), new RegExp(`job=${shear.id}`));
    const job = await server.get("/api/jobs/" + shear.id);
    assert.equal(await page.locator("#job-events tbody tr").count(), job.events.length);
    const lastEvent = job.events[job.events.length - 1];
    assert.ok((await page.locator("#job-events tbody tr").last().innerText()).includes(lastEvent.reason));
    // The fake runner's job.h5 is a few bytes of text, not HDF5: the view says it cannot be drawn,
    // and why, and draws nothing.
    await until("the note on job.h5", async () =>
      (await page.locator("#job-plots-note").innerText()).startsWith("job.h5 cannot be drawn: "));
    const loopError = (await server.raw("/api/jobs/" + shear.id + "/loop")).body.error;
    assert.ok(loopError.length > 0);
    assert.equal(await page.locator("#job-plots-note").innerText(), "job.h5 cannot be drawn: " + loopError);
    assert.equal(await visible(page, "#job-plots"), false);
    await browser.screenshot("job-fake");
    await page.click("#back");
    await until("the campaign view again", async () =>
      (await visible(page, "#detail")) && !(await visible(page, "#job-view")));
    assert.doesNotMatch(page.url(), /job=/);

    // The one failed load of the loop is the page asking for what cannot be drawn, once.
    const failedLoads = browser.errors.filter(e => e.startsWith("console: Failed to load resource"));
    assert.ok(failedLoads.length <= 1, failedLoads.join("\n"));
    assert.deepEqual(browser.errors.filter(e => !failedLoads.includes(e)), []);
  } finally {
    await browser.close();
    const exit = await server.stop();
    fs.rmSync(dir, { recursive: true, force: true });
    assert.equal(exit.code, 0, server.stderr);
  }
});
