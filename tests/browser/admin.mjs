// The experimenter's pages in a real Chromium: logs in at /admin with the admin token, checks
// that every figure of the dashboard loads as an image, opens the analysis page of each study,
// and saves screenshots. Run it after tag.mjs and blocks.mjs, so that there is data to show.
//
//   node tests/browser/admin.mjs BASE_URL ARTIFACT_DIR ADMIN_TOKEN
import { check, log, run } from "./lib.mjs";

const [urlArg, outDir, token] = process.argv.slice(2);
if (!urlArg || !outDir || !token) {
  console.error("usage: node tests/browser/admin.mjs BASE_URL ARTIFACT_DIR ADMIN_TOKEN");
  process.exit(2);
}
const origin = new URL(urlArg).origin;

await run(outDir, "admin", async (h) => {
  const { page } = h;
  await page.goto(`${origin}/admin`);
  await page.getByRole("heading", { name: "Experimenter login" }).waitFor();
  await page.locator("#token").fill(token);
  await page.getByRole("button", { name: "Log in" }).click();
  await page.getByRole("heading", { name: "Dashboard" }).waitFor();
  // Every figure is an image the browser decoded (tag's three, blocks' four).
  await page.waitForFunction(() => [...document.querySelectorAll("figure.plot img")].every((i) => i.complete));
  const sizes = await page.$$eval("figure.plot img", (imgs) => imgs.map((i) => i.naturalWidth));
  check(sizes.length === 7, `the dashboard shows ${sizes.length} figures, not 7`);
  check(sizes.every((w) => w > 0), `a figure did not load: widths ${JSON.stringify(sizes)}`);
  log("dashboard figures", JSON.stringify(sizes));
  await h.shot("01-dashboard.png");
  for (const study of ["tag", "blocks"]) {
    await page.goto(`${origin}/admin/analysis/${study}?include_bots=true`);
    await page.getByRole("heading", { name: `Analysis of ${study}` }).waitFor();
    await page.waitForFunction(() => [...document.querySelectorAll("figure.plot img")].every((i) => i.complete));
    const widths = await page.$$eval("figure.plot img", (imgs) => imgs.map((i) => i.naturalWidth));
    check(widths.every((w) => w > 0), `${study}: an analysis figure did not load: ${JSON.stringify(widths)}`);
    log(`analysis of ${study}: ${widths.length} figures`);
    await h.shot(`02-analysis-${study}.png`);
  }
  log("OK: dashboard and analysis pages");
});
