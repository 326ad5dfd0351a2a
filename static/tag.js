// The tag game: the participant hides on the unit circle, the robot (starting at (0, 0.5)) tries
// to reach them in 10 moves. World coordinates have y up; the canvas maps them to pixels.
import { keepFitted, nextButton, pathSoFar, sendAndPlay, strokePathSoFar } from "./animate.js";

const EXTENT = 1.35; // half the width of the drawn square, in world units (grows to fit a path)
const HOME = [0, 0.5]; // the robot's start
const CATCH = 0.5; // caught when the final distance is below this
const STEP = Math.PI / 36; // 5 degrees per arrow key press (1 degree with Shift)
const ANIMATION_MS = 1000;
const PERSON = "#222";
const TWO_PI = 2 * Math.PI;

const wrapPi = (a) => {
  const r = (((a + Math.PI) % TWO_PI) + TWO_PI) % TWO_PI;
  return r - Math.PI;
};
const wrap2Pi = (a) => ((a % TWO_PI) + TWO_PI) % TWO_PI;

// "about 2 o'clock": the clock face is easier to say than an angle.
function clockText(theta) {
  let hours = Math.round((3 - (wrap2Pi(theta) / TWO_PI) * 12) * 2) / 2;
  hours = ((hours % 12) + 12) % 12;
  if (hours === 0) hours = 12;
  const whole = Math.floor(hours);
  return "about " + (hours === whole ? whole + " o'clock" : "half past " + whole);
}

export function create(root, ctx) {
  const state = ctx.state;
  const prev = typeof state.previous_theta === "number" ? state.previous_theta : null;
  const maxStep = typeof state.max_step === "number" ? state.max_step : Math.PI / 2;

  let theta = null; // the selected hiding place
  let hover = null; // where a click would put it
  let result = null; // the server's answer, once submitted
  let shown = 0; // how much of the robot's path is drawn, in segments (0..10)
  let waiting = false;
  let busy = false;
  let done = false; // the result is fully shown and Next is offered
  let nextState = null;
  let extent = EXTENT;

  const hint = document.createElement("p");
  hint.className = "hint";
  hint.textContent =
    prev === null
      ? "Click anywhere on the circle to choose where to hide (this first place is free)."
      : "Click on the highlighted part of the circle to choose where to hide.";

  const canvas = document.createElement("canvas");
  canvas.className = "tag-canvas";
  canvas.id = "tag-canvas";
  canvas.tabIndex = 0;
  canvas.setAttribute("role", "slider");
  canvas.setAttribute("aria-label", "Hiding place on the circle; use the left and right arrow keys");
  canvas.setAttribute("aria-valuemin", "0");
  canvas.setAttribute("aria-valuemax", "359");
  canvas.dataset.extent = String(EXTENT);
  if (prev !== null) canvas.dataset.previousTheta = String(prev);
  canvas.dataset.maxStep = String(maxStep);

  const choiceLine = document.createElement("p");
  choiceLine.className = "choice";
  choiceLine.setAttribute("aria-live", "polite");

  const hide = document.createElement("button");
  hide.type = "button";
  hide.className = "primary";
  hide.id = "hide";
  hide.textContent = "Hide here";
  hide.addEventListener("click", submit);

  const keys = document.createElement("p");
  keys.className = "small";
  keys.textContent =
    "Keys: \u2190 turns the marker counter-clockwise, \u2192 clockwise (hold Shift for small steps); Enter hides.";

  const outcome = document.createElement("div");
  outcome.className = "outcome";
  outcome.setAttribute("aria-live", "polite");

  const controls = document.createElement("div");
  controls.className = "actions";
  controls.append(hide);

  root.append(hint, canvas, choiceLine, controls, keys, outcome);

  // ------------------------------------------------------------ choosing

  // Keeps a place within the allowed arc; says so when it had to move it.
  function allowed(t) {
    if (prev === null) return { theta: wrap2Pi(t), clamped: false };
    const d = wrapPi(t - prev);
    const limit = maxStep * (1 - 1e-6);
    if (Math.abs(d) <= limit) return { theta: wrap2Pi(t), clamped: false };
    return { theta: wrap2Pi(prev + Math.sign(d) * limit), clamped: true };
  }

  function select(t, why) {
    const a = allowed(t);
    theta = a.theta;
    const deg = Math.round((theta * 180) / Math.PI) % 360;
    canvas.setAttribute("aria-valuenow", String(deg));
    canvas.setAttribute("aria-valuetext", clockText(theta));
    canvas.dataset.theta = String(theta);
    let text = "You will hide at " + clockText(theta) + ".";
    if (a.clamped) text += " That is as far as you can move this time (a quarter turn).";
    else if (why) text += " " + why;
    choiceLine.textContent = text;
    updateButton();
    draw();
  }

  function updateButton() {
    hide.disabled = busy || waiting || result !== null;
    hide.textContent = waiting ? "Please wait\u2026" : "Hide here";
  }

  function toWorld(ev) {
    const r = canvas.getBoundingClientRect();
    const x = ((ev.clientX - r.left) / r.width) * 2 * extent - extent;
    const y = extent - ((ev.clientY - r.top) / r.height) * 2 * extent;
    return [x, y];
  }

  canvas.addEventListener("click", (ev) => {
    if (result !== null || busy) return;
    const [x, y] = toWorld(ev);
    const r = Math.hypot(x, y);
    if (r < 0.35) {
      choiceLine.textContent = "Click on the circle itself to choose a place.";
      return;
    }
    select(Math.atan2(y, x));
    canvas.focus();
  });

  canvas.addEventListener("mousemove", (ev) => {
    if (result !== null) return;
    const [x, y] = toWorld(ev);
    hover = Math.hypot(x, y) < 0.35 ? null : allowed(Math.atan2(y, x)).theta;
    draw();
  });
  canvas.addEventListener("mouseleave", () => {
    hover = null;
    draw();
  });

  async function submit() {
    if (result !== null || busy) return;
    if (theta === null) {
      choiceLine.textContent = "Choose a place on the circle first.";
      return;
    }
    if (waiting) return;
    await sendAndPlay(ctx, { theta }, ANIMATION_MS, {
      setBusy: (b) => {
        busy = b;
        updateButton();
      },
      got: (answer) => {
        result = answer.result;
        nextState = answer.state;
        hover = null;
        // A robot that wandered far off is still drawn whole: zoom out to fit its path.
        const far = Math.max(...result.path.map(([x, y]) => Math.max(Math.abs(x), Math.abs(y))));
        extent = Math.max(EXTENT, far + 0.15);
        updateButton();
        controls.hidden = true;
        keys.hidden = true;
        choiceLine.textContent = "You hid at " + clockText(theta) + ".";
        hint.textContent = "The robot moves\u2026";
      },
      stopped: () => done,
      show: (s) => {
        shown = s;
        draw();
      },
      end: showOutcome,
    });
  }

  // ------------------------------------------------------------ the result

  function showOutcome() {
    done = true;
    hint.textContent = "Where the robot ended, and where you hid.";
    const distance = document.createElement("p");
    distance.className = "distance";
    distance.id = "distance";
    distance.textContent = "Distance: " + Number(result.distance).toFixed(2);
    const verdict = document.createElement("p");
    verdict.className = "verdict " + (result.caught ? "caught" : "free");
    verdict.id = "verdict";
    verdict.textContent = result.caught ? "Caught!" : "Not caught";
    const { row, next } = nextButton(ctx, nextState);
    outcome.append(distance, verdict, row);
    next.focus();
  }

  // ------------------------------------------------------------ drawing

  function draw() {
    const g = canvas.getContext("2d");
    const size = canvas.width;
    if (!size) return;
    const s = size / (2 * extent);
    const px = (p) => [(p[0] + extent) * s, (extent - p[1]) * s];
    const unit = size / 420; // line widths scale with the canvas
    const [cx, cy] = px([0, 0]);
    g.clearRect(0, 0, size, size);

    // The circle, and the part of it the participant may reach now.
    g.lineWidth = 2 * unit;
    g.strokeStyle = "#9a9a9a";
    g.setLineDash(prev === null ? [] : [6 * unit, 6 * unit]);
    g.beginPath();
    g.arc(cx, cy, s, 0, TWO_PI);
    g.stroke();
    g.setLineDash([]);
    if (result === null) {
      g.lineWidth = 14 * unit;
      g.strokeStyle = "rgba(46, 160, 67, 0.35)";
      g.lineCap = "round";
      g.beginPath();
      if (prev === null) g.arc(cx, cy, s, 0, TWO_PI);
      else g.arc(cx, cy, s, -(prev + maxStep), -(prev - maxStep));
      g.stroke();
      g.lineCap = "butt";
    }

    // The last hiding place (hollow), the hover preview, the selection.
    if (prev !== null && result === null) {
      person(g, px([Math.cos(prev), Math.sin(prev)]), unit, "hollow");
      label(g, px([1.12 * Math.cos(prev), 1.12 * Math.sin(prev)]), "last place", unit, "#666");
    }
    if (hover !== null && result === null && hover !== theta) {
      person(g, px([Math.cos(hover), Math.sin(hover)]), unit, "ghost");
    }

    const robotColor = ctx.robotColor;
    if (result === null) {
      robot(g, px(HOME), unit, robotColor);
      label(g, px([HOME[0], HOME[1] - 0.14]), "robot", unit, "#555");
      if (theta !== null) {
        person(g, px([Math.cos(theta), Math.sin(theta)]), unit, "solid");
        label(g, px([1.17 * Math.cos(theta), 1.17 * Math.sin(theta)]), "you", unit, PERSON);
      }
      return;
    }

    // After the choice: the robot's path so far, its catch zone at the end, and the person.
    const path = result.path;
    const { whole, tip } = pathSoFar(path, shown);
    const hidden = result.person || [Math.cos(result.theta), Math.sin(result.theta)];
    person(g, px(hidden), unit, "solid");
    label(g, px([hidden[0] * 1.17, hidden[1] * 1.17]), "you", unit, PERSON);

    g.strokeStyle = robotColor;
    g.lineWidth = 3 * unit;
    g.lineJoin = "round";
    strokePathSoFar(g, path, whole, tip, px);
    g.fillStyle = robotColor;
    for (let i = 0; i <= whole; i++) {
      const [x, y] = px(path[i]);
      g.beginPath();
      g.arc(x, y, 3 * unit, 0, TWO_PI);
      g.fill();
    }
    if (done) {
      const [x, y] = px(tip);
      g.strokeStyle = result.caught ? "rgba(200, 30, 30, 0.8)" : "rgba(90, 90, 90, 0.6)";
      g.lineWidth = 2 * unit;
      g.setLineDash([5 * unit, 5 * unit]);
      g.beginPath();
      g.arc(x, y, CATCH * s, 0, TWO_PI);
      g.stroke();
      g.setLineDash([]);
    }
    robot(g, px(tip), unit, robotColor);
  }

  // The person: a circle (solid when chosen, hollow for the last place, faint for hover).
  function person(g, [x, y], unit, kind) {
    g.beginPath();
    g.arc(x, y, 11 * unit, 0, TWO_PI);
    if (kind === "solid") {
      g.fillStyle = PERSON;
      g.fill();
      g.lineWidth = 3 * unit;
      g.strokeStyle = "#fff";
      g.stroke();
    } else if (kind === "hollow") {
      g.fillStyle = "#fff";
      g.fill();
      g.lineWidth = 3 * unit;
      g.strokeStyle = "#777";
      g.stroke();
    } else {
      g.fillStyle = "rgba(34, 34, 34, 0.25)";
      g.fill();
    }
  }

  // The robot: a square in its colour, so it differs from the person by shape, not only colour.
  function robot(g, [x, y], unit, color) {
    const h = 11 * unit;
    g.fillStyle = color;
    g.fillRect(x - h, y - h, 2 * h, 2 * h);
    g.lineWidth = 2 * unit;
    g.strokeStyle = "#fff";
    g.strokeRect(x - h, y - h, 2 * h, 2 * h);
  }

  function label(g, [x, y], text, unit, color) {
    g.font = Math.round(13 * unit) + "px system-ui, sans-serif";
    g.textAlign = "center";
    g.textBaseline = "middle";
    g.lineWidth = 4 * unit;
    g.strokeStyle = "rgba(255,255,255,0.9)";
    g.strokeText(text, x, y);
    g.fillStyle = color;
    g.fillText(text, x, y);
  }

  keepFitted(canvas, 420, 1, draw);
  updateButton();

  return {
    submitted: () => result !== null || busy,
    setWaiting(w) {
      waiting = w;
      updateButton();
    },
    focus: () => canvas.focus(),
    key(e) {
      const onButton = e.target instanceof HTMLButtonElement || e.target instanceof HTMLAnchorElement;
      if (busy) return;
      if (result !== null) {
        if (e.key === "Enter" && done && !onButton && !e.repeat) {
          e.preventDefault();
          ctx.next(nextState);
        }
        return;
      }
      if (e.key === "ArrowLeft" || e.key === "ArrowRight") {
        e.preventDefault();
        const step = e.shiftKey ? STEP / 5 : STEP;
        const from = theta !== null ? theta : prev !== null ? prev : 0;
        select(from + (e.key === "ArrowLeft" ? step : -step));
      } else if (e.key === "Enter" && !onButton && !e.repeat) {
        e.preventDefault();
        submit();
      }
    },
  };
}

