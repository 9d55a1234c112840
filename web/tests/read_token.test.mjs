// The status page against a server whose read routes need the token (`serve --bind 0.0.0.0
// --token-file F`, reached on 127.0.0.1): the page itself loads, asks for the token on the first
// 401, then shows the campaigns with it; the token lives in sessionStorage (a reload needs no
// prompt), never in the URL, and a wrong one is said to be refused.
import assert from "node:assert/strict";
import fs from "node:fs";
import path from "node:path";
import { test } from "node:test";

import { Browser, CHROMIUM, Server, env, tempDir, until } from "./common.mjs";

const skip = fs.existsSync(CHROMIUM) ? false
  : CHROMIUM + " is not installed (scripts/setup.sh installs chromium)";

const visible = (page, sel) => page.locator(sel).isVisible();
const TOKEN = "browser-read-token";

test("BrowserPages.StatusPageAsksForTheTokenAndThenShowsTheCampaigns", { skip, timeout: 120000 }, async () => {
  const dir = tempDir("gs-browser-token");
  fs.writeFileSync(path.join(dir, "token"), TOKEN + "\n");
  const server = await Server.start(env("GS_FAKE_BIN"), dir, {
    workers: 1, extraEnv: { GRAINSWEEP_FAKE_RUNNER_MS: "20" }, token: TOKEN,
    extraArgs: ["--bind", "0.0.0.0", "--token-file", path.join(dir, "token")] });
  const browser = await Browser.launch();
  const page = browser.page;
  try {
    const anonymous = await fetch(server.url("/api/campaigns"));
    assert.equal(anonymous.status, 401, "the server's reads do not need the token");
    const spec = fs.readFileSync(path.join(env("GS_EXAMPLES"), "quick.json"), "utf8");
    const posted = await server.post("/api/campaigns", spec);
    assert.equal(posted.status, 201, JSON.stringify(posted.body));

    await page.goto(server.url("/"));
    await until("the token prompt", async () => await visible(page, "#token-form"));
    assert.equal(await page.locator("#campaigns tbody tr").count(), 0);
    await browser.screenshot("read-token-prompt");

    await page.fill("#token-input", "not-the-token");
    await page.click("#token-form button");
    await until("the wrong token refused", async () =>
      (await visible(page, "#token-form")) &&
      (await page.locator("#token-note").innerText()) === "that token was refused");

    await page.fill("#token-input", TOKEN);
    await page.click("#token-form button");
    await until("the campaign row", async () =>
      (await page.locator("#campaigns tbody tr.click").count()) === 1);
    assert.match(await page.locator("#campaigns tbody tr.click").innerText(), /quick/);
    assert.equal(await visible(page, "#token-form"), false);
    assert.doesNotMatch(page.url(), /token/);
    assert.equal(await page.evaluate(() => sessionStorage.getItem("grainsweep-token")), TOKEN);
    await browser.screenshot("read-token-campaigns");

    // A reload in the same tab keeps the token: no prompt.
    await page.reload();
    await until("the campaign row after a reload", async () =>
      (await page.locator("#campaigns tbody tr.click").count()) === 1);
    assert.equal(await visible(page, "#token-form"), false);

    // The 401s the page was answered are what Chromium logs; nothing else went wrong.
    const other = browser.errors.filter(e => !/status of 401/.test(e));
    assert.deepEqual(other, []);
  } finally {
    await browser.close();
    const exit = await server.stop();
    fs.rmSync(dir, { recursive: true, force: true });
    assert.equal(exit.code, 0, server.stderr);
  }
});
