// Plays the whole blocks study in a real Chromium, as a participant would, and saves screenshots.
//
//   node tests/browser/blocks.mjs BASE_URL [ARTIFACT_DIR] [LABEL]
//
// As tag.mjs; the server should run a small study (`--blocks-interactions 2
// --practice-interactions 1`, with a short `--pretrain-interactions`).
import { check, enter, log, parseArgs, playThrough, run } from "./lib.mjs";

const { entryUrl, outDir } = parseArgs("blocks.mjs", "blocks");
const COLOURS = ["red", "orange", "green", "blue", "purple"];

await run(outDir, "blocks", async (h) => {
  const { page } = h;
  await enter(h, entryUrl);
  let resultShot = false;
  await playThrough(h, ".block-row", async ({ round, part }) => {
    const pick = round % 5;
    if (round === 3) {
      // Keyboard: → from no selection goes to the first block, then on; Enter picks.
      await page.locator("#block-0").focus();
      for (let i = 0; i <= pick; i++) await page.keyboard.press("ArrowRight");
      check((await page.locator(".block.selected").getAttribute("data-index")) === String(pick), "the arrow keys did not select");
      await page.keyboard.press("Enter");
    } else {
      await page.locator(`#block-${pick}`).click();
      check((await page.locator(`#block-${pick}`).getAttribute("aria-checked")) === "true", "the click did not select");
      await page.locator("#pick").click();
    }
    await page.locator("#verdict").waitFor();
    const verdict = (await page.locator("#verdict").textContent()).trim();
    const detail = (await page.locator("#detail").textContent()).trim();
    check(verdict === "Match!" || verdict === "No match", `unexpected verdict ${JSON.stringify(verdict)}`);
    check(detail.includes(`block ${pick + 1} (${COLOURS[pick]})`), `the result does not name the block picked: ${detail}`);
    log(`  picked ${pick + 1}: ${verdict} ${detail}`);
    if (part === "Part 1 of 2" && !resultShot) {
      resultShot = true;
      await h.shot("03-result.png");
    }
  });
});
