// What the browser scripts share: Chromium, a participant's page with its checks, and the run.
import { chromium } from "playwright-core";
import { mkdir, writeFile } from "node:fs/promises";
import path from "node:path";

export const STEP_MS = 30_000; // one page step
export const TRAINING_MS = 180_000; // the robots may still be training
const TOTAL_MS = 420_000;
const METHOD_NAMES = /\b(RILI|LILI|SILI)\b/i;

export const log = (...a) => console.log("[browser]", ...a);

export class Failure extends Error {}
export function check(cond, message) {
  if (!cond) throw new Failure(message);
}

/// Reads `BASE_URL [ARTIFACT_DIR] [LABEL]`: the entry URL of the study, and where to save.
export function parseArgs(script, defaultStudy) {
  const [urlArg, outDir = "target/browser-artifacts", label = "browser-test"] = process.argv.slice(2);
  if (!urlArg) {
    console.error(`usage: node ${script} BASE_URL [ARTIFACT_DIR] [LABEL]`);
    process.exit(2);
  }
  const base = new URL(urlArg);
  const entryUrl = `${base.origin}/s/${encodeURIComponent(defaultStudy)}?label=${encodeURIComponent(label)}`;
  return { entryUrl, outDir };
}

/// Opens Chromium, runs `play(p)` with a page and its helpers, and exits 0 or 1.
export async function run(outDir, prefix, play) {
  const watchdog = setTimeout(() => {
    console.error(`[browser] FAILED: gave up after ${TOTAL_MS / 1000} s`);
    process.exit(1);
  }, TOTAL_MS);
  await mkdir(outDir, { recursive: true });
  const browser = await chromium.launch({
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
    // Without the background-networking flags Chromium's connections are refused here.
    args: [
      "--headless",
      "--no-sandbox",
      "--disable-gpu",
      "--disable-quic",
      "--no-first-run",
      "--disable-background-networking",
      "--disable-component-update",
      "--disable-sync",
    ],
  });
  const problems = []; // uncaught exceptions and console errors other than failed requests
  const consoleLines = [];
  let page;
  let exitCode = 0;
  try {
    const context = await browser.newContext({ viewport: { width: 900, height: 1000 } });
    page = await context.newPage();
    page.setDefaultTimeout(STEP_MS);
    page.on("pageerror", (e) => problems.push(`page error: ${e.message}`));
    page.on("console", (m) => {
      consoleLines.push(`${m.type()}: ${m.text()}`);
      // A 4xx/5xx answer is logged by Chromium as a failed resource; the page shows those itself.
      if (m.type() === "error" && !/Failed to load resource/.test(m.text())) problems.push(`console: ${m.text()}`);
    });
    const helpers = {
      page,
      async shot(name) {
        const file = path.join(outDir, `${prefix}-${name}`);
        await page.screenshot({ path: file, fullPage: true, caret: "initial" });
        log("screenshot", file);
      },
      // Nothing on the page may name the methods behind the robots.
      async noMethodNames(where) {
        const text = await page.evaluate(() => document.title + "\n" + document.body.innerText);
        const found = text.match(METHOD_NAMES);
        check(!found, `${where}: the page names a method: ${found && found[0]}`);
      },
      async noAlert(where) {
        const alert = (await page.locator("#alert").textContent()).trim();
        check(alert === "", `${where}: the page shows an error: ${alert}`);
      },
      progress: async () => (await page.locator("#progress").textContent()).trim(),
    };
    await play(helpers);
    check(problems.length === 0, `the page reported problems:\n  ${problems.join("\n  ")}`);
  } catch (err) {
    exitCode = 1;
    console.error("[browser] FAILED:", err instanceof Failure ? err.message : err);
    if (page) {
      const file = path.join(outDir, `${prefix}-failure.png`);
      try {
        await page.screenshot({ path: file, fullPage: true, caret: "initial" });
        console.error("[browser] screenshot of the failure:", file);
      } catch (_) {
        // the page may be gone
      }
    }
    if (problems.length) console.error("[browser] page problems:\n  " + problems.join("\n  "));
  } finally {
    await writeFile(path.join(outDir, `${prefix}-console.log`), consoleLines.join("\n") + "\n").catch(() => {});
    await browser.close();
    clearTimeout(watchdog);
  }
  process.exit(exitCode);
}

/// Consent and instructions, with screenshots.
export async function enter(h, entryUrl) {
  const { page } = h;
  log("open", entryUrl);
  await page.goto(entryUrl);
  await page.getByRole("heading", { name: "Consent" }).waitFor();
  const consent = (await page.locator(".consent-text").textContent()).trim();
  check(consent.length > 0, "the consent text is empty");
  await h.noMethodNames("consent");
  await h.noAlert("consent");
  await h.shot("01-consent.png");
  await page.getByRole("button", { name: "I agree" }).click();
  await page.getByRole("heading", { name: "How to play" }).waitFor();
  await h.noMethodNames("instructions");
  await h.shot("02-instructions.png");
  await page.getByRole("button", { name: "Continue" }).click();
}

/// Plays every round with `playRound`, continues at the break, and checks the end page.
/// `gameSelector` matches the game's main element, which each round renders anew.
export async function playThrough(h, gameSelector, playRound) {
  const { page } = h;
  const seen = []; // [part, k, N] per round played
  let round = 0;
  let breakSeen = false;
  for (;;) {
    await page.waitForFunction(
      (sel) =>
        document.querySelector(`${sel}:not([data-played])`) ||
        document.querySelector("#completion-code") ||
        [...document.querySelectorAll("h1")].some((x) => /break/i.test(x.textContent)),
      gameSelector,
      { timeout: STEP_MS },
    );
    if (await page.locator("#completion-code").count()) break;
    if (!(await page.locator(gameSelector).count())) {
      check(!breakSeen, "the break came twice");
      breakSeen = true;
      await page.getByText("Now you will play with Robot B").waitFor();
      await h.noMethodNames("break");
      await h.shot("04-break.png");
      await page.getByRole("button", { name: "Continue" }).click();
      await page.getByText("Now you will play with Robot B").waitFor({ state: "detached" });
      continue;
    }
    // Wait out any training before playing (the page polls the server by itself).
    await page.waitForFunction(() => document.getElementById("waiting").hidden, null, { timeout: TRAINING_MS });
    const where = await h.progress();
    const m = where.match(/^(Practice|Part 1 of 2|Part 2 of 2) \u00b7 Interaction (\d+) of (\d+)$/);
    check(m, `unexpected progress line: ${JSON.stringify(where)}`);
    const [, part, k, n] = m;
    round += 1;
    log(`round ${round}: ${where}`);
    await h.noMethodNames(where);
    check((await page.locator(".robot-badge").count()) === 1, `${where}: no robot name shown`);

    // A reload in the middle of block 1 must come back to the same interaction.
    if (part === "Part 1 of 2" && k === "2") {
      await page.reload();
      await page.locator(gameSelector).waitFor();
      const again = await h.progress();
      check(again === where, `after a reload the page shows ${JSON.stringify(again)}, not ${JSON.stringify(where)}`);
      log("reload came back to", again);
    }

    await playRound({ round, part, k: Number(k), n: Number(n), where });
    await page.locator("#next").waitFor();
    await h.noAlert(where);
    seen.push([part, Number(k), Number(n)]);
    await page.locator(gameSelector).evaluate((c) => c.setAttribute("data-played", ""));
    if (round % 2) await page.locator("#next").click();
    else await page.keyboard.press("Enter"); // Next is focused; Enter moves on too
  }

  const code = (await page.locator("#completion-code").textContent()).trim();
  check(code.length > 0, "the completion code is empty");
  await h.noMethodNames("done");
  await h.noAlert("done");
  await h.shot("05-done.png");
  log("completion code", code);
  await page.reload();
  await page.locator("#completion-code").waitFor();
  check((await page.locator("#completion-code").textContent()).trim() === code, "a reload changed the code");

  // Every block was played in order, 1..N, with the break between blocks 1 and 2.
  check(breakSeen, "there was no break");
  for (const part of ["Practice", "Part 1 of 2", "Part 2 of 2"]) {
    const ks = seen.filter(([p]) => p === part);
    check(ks.length > 0, `no ${part} rounds were played`);
    const n = ks[0][2];
    check(
      ks.length === n && ks.every(([, k, nn], i) => k === i + 1 && nn === n),
      `${part}: played ${JSON.stringify(ks.map(([, k]) => k))} of ${n}`,
    );
  }
  log(`OK: ${round} rounds, completion code ${code}`);
}
