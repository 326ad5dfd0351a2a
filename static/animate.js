// What the two games share: the robot's path drawn segment by segment.

// Animates a robot path of `segments` segments over `ms`,
// calling step(shown) on each frame (shown grows from 0 to segments) and finish() once.
function animatePath(segments, ms, step, finish) {
  let ended = false;
  const end = () => {
    if (ended) return;
    ended = true;
    finish();
  };
  const reduceMotion = window.matchMedia && window.matchMedia("(prefers-reduced-motion: reduce)").matches;
  if (reduceMotion || segments <= 0) {
    end();
    return;
  }
  const start = performance.now();
  const frame = (now) => {
    if (ended) return;
    // A frame time may be a little earlier than the start.
    const shown = Math.max(0, Math.min(segments, ((now - start) / ms) * segments));
    step(shown);
    if (shown >= segments) end();
    else requestAnimationFrame(frame);
  };
  requestAnimationFrame(frame);
  setTimeout(end, ms + 500); // in case frames are throttled
}

// Sends a choice and plays the answer: setBusy(true) and setBusy(false) around the call; with an
// answer, got(answer), then its robot path played with frame(shown) on each frame and
// end(segments) once, both skipped when stopped() says the round is over already. Returns whether
// an answer came (without one, ctx.submit has said why).
export async function sendAndPlay(ctx, body, ms, { setBusy, got, stopped, frame, end }) {
  setBusy(true);
  const answer = await ctx.submit(body);
  setBusy(false);
  if (!answer) return false;
  got(answer);
  playPath(answer.result.path, ms, stopped, frame, end);
  return true;
}

// Plays a result's robot path (`path` holds segments + 1 points): step(shown) on each frame and
// end(segments) once, both skipped when stopped() says the round is over already.
function playPath(path, ms, stopped, step, end) {
  const segments = path.length - 1;
  animatePath(
    segments,
    ms,
    (s) => {
      if (!stopped()) step(s);
    },
    () => {
      if (!stopped()) end(segments);
    },
  );
}
