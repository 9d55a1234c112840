// The page's "degraded" line, against a real `grainsweep serve`: in red with the health route's
// reasons while something fails (here a Slurm executor whose controller's port nothing listens
// on, so that squeue fails at once and the queue is never known), hidden while the daemon is
// healthy (the same database on threads). Needs no cluster, only Slurm's client commands.
import assert from "node:assert/strict";
import fs from "node:fs";
import path from "node:path";
import { test } from "node:test";

import { Browser, CHROMIUM, Server, env, tempDir, until } from "./common.mjs";

const skip = !fs.existsSync(CHROMIUM) ? CHROMIUM + " is not installed (scripts/setup.sh installs chromium)"
  : !fs.existsSync("/usr/bin/squeue") ? "Slurm's squeue is not installed" : false;

test("BrowserPages.DegradedLineShowsTheHealthReasonsInRed", { skip, timeout: 120000 }, async () => {
  const dir = tempDir("gs-browser-health");
  const conf = path.join(dir, "unreachable-slurm.conf");
  fs.writeFileSync(conf, ["ClusterName=gs", "SlurmctldHost=localhost", "SlurmctldPort=1",
                          "TCPTimeout=1", "MessageTimeout=1",
                          "NodeName=localhost CPUs=1 State=UNKNOWN",
                          "PartitionName=debug Nodes=localhost Default=YES", ""].join("\n"));
  const browser = await Browser.launch();
  const page = browser.page;
  let server = null;
  try {
    server = await Server.start(env("GS_BIN"), dir, {
      workers: 0,
      extraArgs: ["--executor", "slurm", "--slurm-log-dir", path.join(dir, "pilots")],
      extraEnv: { SLURM_CONF: conf },
    });
    await page.goto(server.url("/"));
    const line = await until("the page to say it is degraded", async () => {
      const visible = await page.locator("#health").isVisible();
      return visible ? page.locator("#health").innerText() : null;
    }, 60000, 100);
    const health = await server.get("/api/health");
    assert.equal(health.status, "degraded");
    assert.equal(health.problems[0].what, "executor");
    assert.equal(line, "degraded: " + health.problems.map(p => p.reason).join("; "));
    assert.match(line, /^degraded: the Slurm executor does not know its pilots' state/);
    assert.equal(await page.locator("#health").getAttribute("class"), "err");
    assert.equal(await page.locator("#health").evaluate(e => getComputedStyle(e).color),
                 "rgb(187, 34, 34)");
    await browser.screenshot("health-degraded");
    await server.stop();

    server = await Server.start(env("GS_BIN"), dir, { workers: 0 });
    await page.goto(server.url("/"));
    await until("the page to refresh", async () =>
      /updated/.test(await page.locator("#status").innerText()), 30000, 100);
    assert.equal((await server.get("/api/health")).status, "ok");
    assert.equal(await page.locator("#health").isVisible(), false);
    assert.deepEqual(browser.errors, []);
  } finally {
    await browser.close();
    if (server) await server.stop();
  }
});
