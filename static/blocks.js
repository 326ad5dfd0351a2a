// The blocks game: the participant picks one of five blocks; the robot's arm (starting at
// (0.5, 0)) reaches for one of the same five blocks at (-1 + 0.5k, 1.0) on its side. Its pick is
// the block nearest to where the arm ends. World coordinates have y up, in the participant's view.
import { keepFitted, nextButton, pathSoFar, sendAndPlay, strokePathSoFar } from "./animate.js";

const BLOCKS = [
  { name: "red", color: "#d62728" },
  { name: "orange", color: "#ff7f0e" },
  { name: "green", color: "#2ca02c" },
  { name: "blue", color: "#1f77b4" },
  { name: "purple", color: "#9467bd" },
];
const BLOCK_X = (k) => -1 + 0.5 * k;
const BLOCK_Y = 1.0;
const HOME = [0.5, 0];
const BASE = [0.5, -0.3]; // where the arm is drawn from (the arm itself is a kinematic point)
// The drawn area: five equal columns of width 0.5 centred on the blocks, so the participant's
// row of buttons (a five-column grid) lines up with the robot's row.
const X0 = -1.25;
const X1 = 1.25;
const Y0 = -0.4;
const Y1 = 1.22;
const ANIMATION_MS = 1000;
const TWO_PI = 2 * Math.PI;

export function create(root, ctx) {
  let chosen = null;
  let result = null;
  let shown = 0;
  let waiting = false;
  let busy = false;
  let done = false;
  let nextState = null;

  const robotSide = document.createElement("p");
  robotSide.className = "side-label";
  robotSide.textContent = ctx.robotLabel + "'s blocks";

  const canvas = document.createElement("canvas");
  canvas.className = "blocks-canvas";
  canvas.id = "blocks-canvas";
  canvas.setAttribute("role", "img");
  canvas.setAttribute("aria-label", "The robot's arm and its five blocks, in the same colours and order as yours");

  const yourSide = document.createElement("p");
  yourSide.className = "side-label";
  yourSide.textContent = "Your blocks";

  const row = document.createElement("div");
  row.className = "block-row";
  row.setAttribute("role", "radiogroup");
  row.setAttribute("aria-label", "Your blocks");
  const buttons = BLOCKS.map((b, k) => {
    const btn = document.createElement("button");
    btn.type = "button";
    btn.className = "block";
    btn.id = "block-" + k;
    btn.dataset.index = String(k);
    btn.setAttribute("role", "radio");
    btn.setAttribute("aria-checked", "false");
    btn.setAttribute("aria-label", "Block " + (k + 1) + ", " + b.name);
    btn.style.setProperty("--block", b.color);
    btn.tabIndex = k === 0 ? 0 : -1;
    const num = document.createElement("span");
    num.textContent = String(k + 1);
    btn.append(num);
    btn.addEventListener("click", () => {
      if (result === null && !busy) select(k);
    });
    row.append(btn);
    return btn;
  });

  const choiceLine = document.createElement("p");
  choiceLine.className = "choice";
  choiceLine.setAttribute("aria-live", "polite");
  choiceLine.textContent = "Click the block you want, then press \u201cPick this block\u201d.";

  const pick = document.createElement("button");
  pick.type = "button";
  pick.className = "primary";
  pick.id = "pick";
  pick.textContent = "Pick this block";
  pick.addEventListener("click", submit);
  const controls = document.createElement("div");
  controls.className = "actions";
  controls.append(pick);

  const keys = document.createElement("p");
  keys.className = "small";
  keys.textContent = "Keys: \u2190 and \u2192 move between your blocks; Enter picks.";

  const outcome = document.createElement("div");
  outcome.className = "outcome";
  outcome.setAttribute("aria-live", "polite");

  root.append(robotSide, canvas, yourSide, row, choiceLine, controls, keys, outcome);

  // ------------------------------------------------------------ choosing

  function select(k) {
    chosen = k;
    buttons.forEach((b, i) => {
      b.setAttribute("aria-checked", i === k ? "true" : "false");
      b.classList.toggle("selected", i === k);
      b.tabIndex = i === k ? 0 : -1;
    });
    choiceLine.textContent = "You will pick block " + (k + 1) + " (" + BLOCKS[k].name + ").";
    updateButton();
  }

  function updateButton() {
    pick.disabled = busy || waiting || result !== null;
    pick.textContent = waiting ? "Please wait\u2026" : "Pick this block";
  }

  async function submit() {
    if (result !== null || busy) return;
    if (chosen === null) {
      choiceLine.textContent = "Choose one of your blocks first.";
      return;
    }
    if (waiting) return;
    await sendAndPlay(ctx, { block_index: chosen }, ANIMATION_MS, {
      setBusy: (b) => {
        busy = b;
        updateButton();
      },
      got: (answer) => {
        result = answer.result;
        nextState = answer.state;
        buttons.forEach((b) => (b.disabled = true));
        updateButton();
        controls.hidden = true;
        keys.hidden = true;
        choiceLine.textContent = "The robot's arm moves\u2026";
      },
      stopped: () => done,
      show: (s) => {
        shown = s;
        draw();
      },
      end: () => {
        showOutcome();
        draw();
      },
    });
  }

  // ------------------------------------------------------------ the result

  function showOutcome() {
    done = true;
    const human = typeof result.human_block === "number" ? result.human_block : result.block_index;
    const robot = result.robot_block;
    choiceLine.textContent = "";
    const verdict = document.createElement("p");
    verdict.id = "verdict";
    verdict.className = "verdict " + (result.match ? "match" : "nomatch");
    verdict.textContent = result.match ? "Match!" : "No match";
    const detail = document.createElement("p");
    detail.id = "detail";
    detail.textContent = result.match
      ? "You both picked block " + (human + 1) + " (" + BLOCKS[human].name + ")."
      : "You picked block " + (human + 1) + " (" + BLOCKS[human].name + "); the robot picked block " +
        (robot + 1) + " (" + BLOCKS[robot].name + ").";
    const [ex, ey] = result.path[result.path.length - 1];
    if (ex < X0 || ex > X1 || ey < Y0 || ey > Y1) {
      detail.textContent += " Its arm ended off the edge of the table; its pick is the block nearest to where it ended.";
    }
    const { row: actions, next } = nextButton(ctx, nextState);
    outcome.append(verdict, detail, actions);
    next.focus();
  }

  // ------------------------------------------------------------ drawing

  function draw() {
    const g = canvas.getContext("2d");
    const w = canvas.width;
    const h = canvas.height;
    if (!w) return;
    const s = w / (X1 - X0);
    // The robot's row lines up with the participant's, so the view cannot zoom out: a point
    // off the table is drawn at its edge.
    const m = 0.04;
    const inside = (p) => [Math.max(X0 + m, Math.min(X1 - m, p[0])), Math.max(Y0 + m, Math.min(Y1 - m, p[1]))];
    const px = (p) => {
      const [x, y] = inside(p);
      return [(x - X0) * s, (Y1 - y) * s];
    };
    const unit = w / 480;
    g.clearRect(0, 0, w, h);

    // The table edge on the robot's side.
    g.fillStyle = "#f1efe9";
    g.fillRect(0, 0, w, h);

    const robotPick = done ? result.robot_block : null;
    const half = 0.15 * s;
    BLOCKS.forEach((b, k) => {
      const [x, y] = px([BLOCK_X(k), BLOCK_Y]);
      g.fillStyle = b.color;
      g.fillRect(x - half, y - half, 2 * half, 2 * half);
      g.lineWidth = (robotPick === k ? 6 : 1.5) * unit;
      g.strokeStyle = robotPick === k ? "#111" : "rgba(0,0,0,0.35)";
      g.strokeRect(x - half, y - half, 2 * half, 2 * half);
      g.fillStyle = "#fff";
      g.font = "bold " + Math.round(16 * unit) + "px system-ui, sans-serif";
      g.textAlign = "center";
      g.textBaseline = "middle";
      g.fillText(String(k + 1), x, y);
      if (robotPick === k) {
        g.fillStyle = "#111";
        g.font = Math.round(13 * unit) + "px system-ui, sans-serif";
        g.fillText("robot's pick", x, y + half + 14 * unit);
      }
    });

    // The arm: its path so far (after the choice) and the end-effector.
    let tip = HOME;
    if (result !== null) {
      const path = result.path;
      const drawn = pathSoFar(path, shown);
      tip = drawn.tip;
      g.strokeStyle = ctx.robotColor;
      g.lineWidth = 2 * unit;
      g.setLineDash([4 * unit, 4 * unit]);
      strokePathSoFar(g, path, drawn.whole, tip, px);
      g.setLineDash([]);
    }
    const [bx, by] = px(BASE);
    const [tx, ty] = px(tip);
    g.strokeStyle = "#666";
    g.lineWidth = 9 * unit;
    g.lineCap = "round";
    g.beginPath();
    g.moveTo(bx, by);
    g.lineTo(tx, ty);
    g.stroke();
    g.lineCap = "butt";
    g.fillStyle = "#444";
    g.beginPath();
    g.arc(bx, by, 20 * unit, Math.PI, TWO_PI);
    g.fill();
    const off = inside(tip)[0] !== tip[0] || inside(tip)[1] !== tip[1];
    g.beginPath();
    g.arc(tx, ty, 11 * unit, 0, TWO_PI);
    g.fillStyle = off ? "#fff" : ctx.robotColor;
    g.fill();
    g.lineWidth = 3 * unit;
    g.strokeStyle = off ? ctx.robotColor : "#fff";
    g.stroke();
  }

  keepFitted(canvas, 480, (Y1 - Y0) / (X1 - X0), draw);
  updateButton();

  return {
    submitted: () => result !== null || busy,
    setWaiting(w) {
      waiting = w;
      updateButton();
    },
    focus: () => buttons[chosen === null ? 0 : chosen].focus(),
    key(e) {
      const t = e.target;
      const onBlock = t instanceof HTMLElement && t.classList.contains("block");
      const onOtherButton = (t instanceof HTMLButtonElement && !onBlock) || t instanceof HTMLAnchorElement;
      if (busy) return;
      if (result !== null) {
        if (e.key === "Enter" && done && !onOtherButton && !e.repeat) {
          e.preventDefault();
          ctx.next(nextState);
        }
        return;
      }
      if (e.key === "ArrowLeft" || e.key === "ArrowRight") {
        if (onOtherButton) return;
        e.preventDefault();
        const from = chosen === null ? (e.key === "ArrowLeft" ? BLOCKS.length : -1) : chosen;
        const k = Math.max(0, Math.min(BLOCKS.length - 1, from + (e.key === "ArrowLeft" ? -1 : 1)));
        select(k);
        buttons[k].focus();
      } else if (e.key === "Enter" && !onOtherButton && !e.repeat) {
        // Enter on a block picks it (a click on a focused block would only select it).
        e.preventDefault();
        if (onBlock && result === null && !busy) select(Number(t.dataset.index));
        submit();
      }
    },
  };
}

