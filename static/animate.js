// What the two games share: the robot's path drawn segment by segment, the canvas sized to its
// box, and the row with the "Next" button.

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
// answer, got(answer), then its robot path (segments + 1 points) played with show(shown) on each
// frame, shown growing to the number of segments, and end() once after the last, all skipped when
// stopped() says the round is over already. Returns whether an answer came (without one,
// ctx.submit has said why).
export async function sendAndPlay(ctx, body, ms, { setBusy, got, stopped, show, end }) {
  setBusy(true);
  const answer = await ctx.submit(body);
  setBusy(false);
  if (!answer) return false;
  got(answer);
  const segments = answer.result.path.length - 1;
  animatePath(
    segments,
    ms,
    (s) => {
      if (!stopped()) show(s);
    },
    () => {
      if (stopped()) return;
      show(segments);
      end();
    },
  );
  return true;
}

// The row under a result with its "Next" button, which moves on to `nextState`; returns the row
// and the button (to focus once the row is on the page).
export function nextButton(ctx, nextState) {
  const next = document.createElement("button");
  next.type = "button";
  next.className = "primary";
  next.id = "next";
  next.textContent = "Next";
  next.addEventListener("click", () => ctx.next(nextState));
  const row = document.createElement("div");
  row.className = "actions";
  row.append(next);
  return { row, next };
}

// The part of a robot path (`path` of points [x, y]) drawn when `shown` of its segments are:
// the last whole point's index, and the tip part-way along the next segment.
export function pathSoFar(path, shown) {
  const whole = Math.floor(shown);
  let tip = path[whole];
  if (whole < path.length - 1) {
    const frac = shown - whole;
    const a = path[whole];
    const b = path[whole + 1];
    tip = [a[0] + (b[0] - a[0]) * frac, a[1] + (b[1] - a[1]) * frac];
  }
  return { whole, tip };
}

// Strokes a path's first whole + 1 points and then `tip` with `px` turning world points into
// canvas ones, in the line style the caller set.
export function strokePathSoFar(g, path, whole, tip, px) {
  g.beginPath();
  g.moveTo(...px(path[0]));
  for (let i = 1; i <= whole; i++) g.lineTo(...px(path[i]));
  g.lineTo(...px(tip));
  g.stroke();
}

// Keeps the canvas's pixels sized to its width on the page (`fallback` CSS pixels before layout)
// at the screen's pixel ratio, `aspect` times as high as wide, and calls draw() now and after
// every change of size (of the window or of the canvas's box).
export function keepFitted(canvas, fallback, aspect, draw) {
  const fit = () => {
    const css = canvas.getBoundingClientRect().width || fallback;
    const ratio = window.devicePixelRatio || 1;
    const w = Math.round(css * ratio);
    const h = Math.round(w * aspect);
    if (canvas.width !== w || canvas.height !== h) {
      canvas.width = w;
      canvas.height = h;
    }
    draw();
  };
  window.addEventListener("resize", fit);
  if (window.ResizeObserver) new ResizeObserver(fit).observe(canvas);
  fit();
}
