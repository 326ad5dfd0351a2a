// Plays the whole tag study in a real Chromium, as a participant would, and saves screenshots.
//
//   node tests/browser/tag.mjs BASE_URL [ARTIFACT_DIR] [LABEL]
//
// BASE_URL is the server (http://127.0.0.1:PORT, or the study URL it prints); ARTIFACT_DIR gets
// the screenshots (default target/browser-artifacts); LABEL names the participant (default
// browser-test: a fresh label is needed to play again against the same database). The server
// should run a small study (`--tag-interactions 3 --practice-interactions 1`).
import { check, enter, log, parseArgs, playThrough, run } from "./lib.mjs";

const { entryUrl, outDir } = parseArgs("tag.mjs", "tag");
const angleGap = (a, b) => Math.abs(Math.atan2(Math.sin(a - b), Math.cos(a - b)));

await run(outDir, "tag", async (h) => {
  const { page } = h;
  await enter(h, entryUrl);
  let clampChecked = false;
  let resultShot = false;
  await playThrough(h, "#tag-canvas", async ({ round, part }) => {
    const canvas = page.locator("#tag-canvas");
    const info = await canvas.evaluate((c) => ({
      extent: Number(c.dataset.extent),
      prev: c.dataset.previousTheta === undefined ? null : Number(c.dataset.previousTheta),
      maxStep: Number(c.dataset.maxStep),
    }));
    const box = await canvas.boundingBox();
    const pointAt = (theta) => [
      box.x + ((Math.cos(theta) + info.extent) / (2 * info.extent)) * box.width,
      box.y + ((info.extent - Math.sin(theta)) / (2 * info.extent)) * box.height,
    ];
    const selectedTheta = async () => {
      const t = await canvas.getAttribute("data-theta");
      return t === null ? null : Number(t);
    };

    const byKeyboard = round === 3;
    // A click opposite the last place is out of reach: the marker stops at the end of the arc.
    if (info.prev !== null && !clampChecked && !byKeyboard) {
      clampChecked = true;
      await page.mouse.click(...pointAt(info.prev + Math.PI * 0.9));
      const t = await selectedTheta();
      check(
        Math.abs(angleGap(t, info.prev) - info.maxStep) < 0.01,
        `a click out of reach was not clamped to the allowed arc (${t} from ${info.prev})`,
      );
      check(/as far as you can move/.test(await page.locator(".choice").textContent()), "no message about the limit");
    }

    if (byKeyboard) {
      // Keyboard: four steps counter-clockwise from the last place, then Enter.
      await canvas.focus();
      for (let i = 0; i < 4; i++) await page.keyboard.press("ArrowLeft");
      const target = (info.prev ?? 0) + (4 * Math.PI) / 36;
      check(angleGap(await selectedTheta(), target) < 1e-6, "the arrow keys did not move the marker by 4 steps");
      await page.keyboard.press("Enter");
    } else {
      // Mouse: a point on the circle within reach, alternating sides, clicked a little outside
      // the circle: the page snaps it to the nearest point on the circle.
      const target = info.prev === null ? 1.0 + 0.3 * round : info.prev + (round % 2 ? 0.6 : -0.6);
      const [x, y] = pointAt(target);
      const [cx, cy] = [box.x + box.width / 2, box.y + box.height / 2];
      await page.mouse.click(cx + (x - cx) * 1.04, cy + (y - cy) * 1.04);
      check(angleGap(await selectedTheta(), target) < 0.02, "the click did not select the point clicked");
      await page.locator("#hide").click();
    }

    await page.locator("#verdict").waitFor();
    const distance = (await page.locator("#distance").textContent()).trim();
    const verdict = (await page.locator("#verdict").textContent()).trim();
    check(/^Distance: \d+\.\d\d$/.test(distance), `unexpected distance text ${JSON.stringify(distance)}`);
    check(verdict === "Caught!" || verdict === "Not caught", `unexpected verdict ${JSON.stringify(verdict)}`);
    const d = Number(distance.split(": ")[1]);
    // Caught means closer than 0.5 (a shown 0.50 may be either side of it).
    check(Math.abs(d - 0.5) < 0.006 || d < 0.5 === (verdict === "Caught!"), `${distance} does not fit ${verdict}`);
    log(`  ${distance}, ${verdict}`);
    if (part === "Part 1 of 2" && !resultShot) {
      resultShot = true;
      await h.shot("03-result.png");
    }
  });
});
