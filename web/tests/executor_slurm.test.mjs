// The page's line about the Slurm executor, against `grainsweep serve --executor slurm` and the
// real single-node cluster of scripts/test.sh: first through a slurm.conf whose controller port
// nothing listens on (squeue's own failure is shown, in red), then the same database with the
// cluster's own slurm.conf (the pilots are counted, no error). A daemon on threads shows no
// such line (the other browser tests' pages).
import assert from "node:assert/strict";
import fs from "node:fs";
import net from "node:net";
import path from "node:path";
import { test } from "node:test";

import { Browser, CHROMIUM, Server, env, tempDir, until } from "./common.mjs";

const conf = process.env.SLURM_CONF;
const skip = !fs.existsSync(CHROMIUM) ? CHROMIUM + " is not installed (scripts/setup.sh installs chromium)"
  : !conf ? "no Slurm cluster (scripts/test.sh starts one; SLURM_CONF is unset)" : false;

function freePort() {
  return new Promise((resolve, reject) => {
    const s = net.createServer();
    s.on("error", reject);
    s.listen(0, "127.0.0.1", () => { const { port } = s.address(); s.close(() => resolve(port)); });
  });
}

test("BrowserPages.SlurmExecutorLineSaysWhatFailsAndThenCountsThePilots", { skip, timeout: 180000 }, async () => {
  const dir = tempDir("gs-browser-slurm");
  // Beside the cluster's own file: the files it names are found relative to it.
  const unreachable = path.join(path.dirname(conf), "gs-browser-unreachable-" + process.pid + ".conf");
  const dead = await freePort();
  fs.writeFileSync(unreachable, fs.readFileSync(conf, "utf8").split("\n")
    .map(l => l.startsWith("SlurmctldPort=") ? "SlurmctldPort=" + dead : l).join("\n"));
  const args = ["--executor", "slurm", "--slurm-log-dir", path.join(dir, "pilots")];
  const browser = await Browser.launch();
  const page = browser.page;
  let server = null;
  try {
    server = await Server.start(env("GS_BIN"), dir,
                                { workers: 0, extraArgs: args, extraEnv: { SLURM_CONF: unreachable } });
    await page.goto(server.url("/"));
    const failing = await until("the page to say what fails", async () => {
      const text = await page.locator("#executor").innerText().catch(() => "");
      return /squeue failed/.test(text) ? text : null;
    }, 90000, 250);
    assert.match(failing, /^Slurm: the pilots' state is unknown: squeue failed.*; retrying$/s);
    assert.equal(await page.locator("#executor").getAttribute("class"), "err");
    const health = await server.get("/api/health");
    assert.equal(health.executor.queue_known, false);
    assert.ok(failing.includes(health.executor.last_error), "the page shows the API's reason: " + failing);
    await browser.screenshot("executor-slurm-unreachable");
    await server.stop();

    server = await Server.start(env("GS_BIN"), dir, { workers: 0, extraArgs: args });
    await page.goto(server.url("/"));
    const answering = await until("the page to count the pilots", async () => {
      const text = await page.locator("#executor").innerText().catch(() => "");
      return /pilot\(s\) running/.test(text) ? text : null;
    }, 60000, 250);
    assert.equal(answering, "Slurm: 0 pilot(s) running, 0 pending");
    assert.equal(await page.locator("#executor").getAttribute("class"), "muted");
    await browser.screenshot("executor-slurm-answering");
    assert.deepEqual(browser.errors, []);
  } finally {
    await browser.close();
    if (server) await server.stop();
    fs.rmSync(unreachable, { force: true });
  }
});
