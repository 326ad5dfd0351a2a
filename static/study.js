// The participant flow: enters the study, renders each phase from the server's state, and hands
// the game phases to the game module (static/tag.js or static/blocks.js). It talks only to the
// JSON API; the server is authoritative, so a reload asks it where the participant is.
import { create as blocks } from "./blocks.js";
import { create as tag } from "./tag.js";

const GAMES = { tag, blocks };

const app = document.getElementById("app");
const view = document.getElementById("view");
const alertBox = document.getElementById("alert");
const progressLine = document.getElementById("progress");
const waitingBox = document.getElementById("waiting");
const waitingReason = document.getElementById("waiting-reason");
const waitingProgress = document.getElementById("waiting-progress");

const study = app.dataset.study;
const gameName = app.dataset.game;
const storageKey = "study:" + study;
const POLL_MS = 2000;

let session = null; // {participant, token, identity}
let current = null; // the game on screen: {key, game}
let pollTimer = null;
let redirectTimer = null;

// ---------------------------------------------------------------- the API

class ApiError extends Error {
  constructor(status, message) {
    super(message);
    this.status = status;
  }
}

async function api(method, path, body) {
  const headers = { Accept: "application/json" };
  if (body !== undefined) headers["Content-Type"] = "application/json";
  if (session && session.token) headers.Authorization = "Bearer " + session.token;
  let res;
  try {
    res = await fetch(path, {
      method,
      headers,
      body: body === undefined ? undefined : JSON.stringify(body),
      cache: "no-store",
    });
  } catch (_) {
    throw new ApiError(0, "Could not reach the server. Please check your connection and try again.");
  }
  const text = await res.text();
  let data = null;
  if (text) {
    try {
      data = JSON.parse(text);
    } catch (_) {
      data = null;
    }
  }
  if (!res.ok) {
    const message =
      data && typeof data.error === "string" && data.error
        ? data.error
        : ("The server answered " + res.status + " " + res.statusText).trim() + ".";
    throw new ApiError(res.status, message);
  }
  if (data === null) throw new ApiError(res.status, "The server sent an answer this page cannot read.");
  return data;
}

const participantPath = (suffix) =>
  "/api/participants/" + encodeURIComponent(session.participant) + (suffix || "");

// ---------------------------------------------------------------- messages

function showError(err) {
  alertBox.textContent = err && err.message ? err.message : String(err);
}

function clearError() {
  alertBox.textContent = "";
}

function setWaiting(waiting) {
  if (!waiting) {
    waitingBox.hidden = true;
    return;
  }
  waitingBox.hidden = false;
  waitingReason.textContent = waiting.reason || "Please wait a moment…";
  if (typeof waiting.progress === "number") {
    waitingProgress.hidden = false;
    waitingProgress.value = Math.max(0, Math.min(1, waiting.progress));
    waitingProgress.textContent = Math.round(waiting.progress * 100) + "%";
  } else {
    waitingProgress.hidden = true;
  }
}

// While the server says to wait, ask it again every two seconds.
function schedulePoll() {
  if (pollTimer !== null) return;
  pollTimer = setTimeout(async () => {
    pollTimer = null;
    try {
      show(await api("GET", participantPath()));
    } catch (err) {
      showError(err);
      schedulePoll();
    }
  }, POLL_MS);
}

function stopPolling() {
  if (pollTimer !== null) clearTimeout(pollTimer);
  pollTimer = null;
}

// ---------------------------------------------------------------- small DOM helpers

function el(tag, attrs, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v === null || v === undefined || v === false) continue;
    if (k === "class") node.className = v;
    else if (k === "text") node.textContent = v;
    else if (k.startsWith("on")) node.addEventListener(k.slice(2), v);
    else node.setAttribute(k, v === true ? "" : v);
  }
  for (const c of children) {
    if (c === null || c === undefined || c === false) continue;
    node.append(c);
  }
  return node;
}

function heading(text) {
  return el("h1", { tabindex: "-1", text });
}

function replaceView(...nodes) {
  view.replaceChildren(...nodes.filter((n) => n !== null && n !== undefined && n !== false));
}

// Runs one user action: the view's buttons are disabled while the request is out, the next
// state is shown on success, and the error is shown (and the buttons given back) on failure.
async function act(request) {
  clearError();
  const buttons = [...view.querySelectorAll("button")];
  buttons.forEach((b) => (b.disabled = true));
  try {
    show(await request());
  } catch (err) {
    showError(err);
    buttons.forEach((b) => (b.disabled = false));
  }
}

function button(label, onclick, cls) {
  return el("button", { type: "button", class: cls || "primary", onclick, text: label });
}

// ---------------------------------------------------------------- phases

function show(state) {
  setWaiting(state.waiting);
  if (state.waiting) schedulePoll();
  else stopPolling();

  const phase = state.phase;
  if (phase === "practice" || phase === "block1" || phase === "block2") {
    showGame(state);
    return;
  }
  current = null;
  progressLine.hidden = true;
  const render = {
    consent: showConsent,
    instructions: showInstructions,
    break: showBreak,
    done: showDone,
    declined: showDeclined,
  }[phase];
  if (!render) {
    showError("This page does not know the step \u201c" + phase + "\u201d. Please reload the page.");
    return;
  }
  render(state);
  const h = view.querySelector("h1");
  if (h) h.focus();
}

function showConsent(state) {
  replaceView(
    heading("Consent"),
    el("div", { class: "consent-text", text: state.consent_text || "" }),
    el(
      "div",
      { class: "actions" },
      button("I agree", () => act(() => api("POST", participantPath("/consent"), { agree: true }))),
      button(
        "I do not agree",
        () => act(() => api("POST", participantPath("/consent"), { agree: false })),
        "secondary",
      ),
    ),
  );
}

const INSTRUCTIONS = {
  tag: [
    "You will play a game of tag with robots.",
    "In each round you hide somewhere on the circle. The robot starts inside the circle and " +
      "tries to reach you. It decides how it will move before you choose, and its plan is " +
      "sealed, so it cannot see where you hide.",
    "To hide, click a place on the circle (or move the marker with the \u2190 and \u2192 " +
      "keys) and press \u201cHide here\u201d (or Enter).",
    "Each move can be at most a quarter turn around the circle from your last hiding place. " +
      "The places you can reach are highlighted.",
    "After you hide you see the robot's path. You are caught if the robot ends closer to you " +
      "than half the circle's radius.",
  ],
  blocks: [
    "You will pick blocks together with robots.",
    "In each round you pick one of your five coloured blocks. The robot has the same five " +
      "colours in the same order and tries to pick the same block as you. It decides before " +
      "you choose, and its plan is sealed, so it cannot see your pick.",
    "To pick, click a block (or move with the \u2190 and \u2192 keys) and press " +
      "\u201cPick this block\u201d (or Enter).",
    "After you pick you see the robot's arm move. Its pick is the block its arm ends nearest to.",
  ],
};

function showInstructions() {
  const paragraphs = (INSTRUCTIONS[gameName] || INSTRUCTIONS.tag).map((t) => el("p", { text: t }));
  replaceView(
    heading("How to play"),
    ...paragraphs,
    el(
      "p",
      {},
      "You will play with two robots, one after the other, with a short break between. " +
        "Before that you play a few practice rounds with a practice robot; ",
      el("strong", { text: "practice rounds are not recorded as data" }),
      ".",
    ),
    el(
      "div",
      { class: "actions" },
      button("Continue", () => act(() => api("POST", participantPath("/continue"), {}))),
    ),
  );
}

function showBreak() {
  replaceView(
    heading("Time for a short break"),
    el("p", { text: "You have finished the rounds with Robot A. Take a breath." }),
    el("p", { class: "lead", text: "Now you will play with Robot B." }),
    el(
      "div",
      { class: "actions" },
      button("Continue", () => act(() => api("POST", participantPath("/continue"), {}))),
    ),
  );
}

function completionBlock(state) {
  const nodes = [];
  if (state.completion_code) {
    const code = el("p", { class: "completion-code", id: "completion-code", text: state.completion_code });
    const copy = button(
      "Copy code",
      async () => {
        try {
          await navigator.clipboard.writeText(state.completion_code);
          copy.textContent = "Copied";
        } catch (_) {
          copy.textContent = "Select the code to copy it";
        }
      },
      "secondary",
    );
    nodes.push(el("p", { text: "Your completion code:" }), code, el("div", { class: "actions" }, copy));
  }
  if (state.completion_url) {
    const seconds = 10;
    const countdown = el("span", { text: String(seconds) });
    const stay = button(
      "Stay on this page",
      () => {
        clearInterval(redirectTimer);
        redirectTimer = null;
        note.textContent = "You can use the link above whenever you are ready.";
      },
      "secondary",
    );
    const note = el("p", { class: "small" }, "You will be taken there in ", countdown, " seconds. ", stay);
    nodes.push(
      el("p", {}, el("a", { href: state.completion_url, class: "button-link", text: "Return to the study website" })),
      note,
    );
    let left = seconds;
    if (redirectTimer !== null) clearInterval(redirectTimer);
    redirectTimer = setInterval(() => {
      left -= 1;
      countdown.textContent = String(Math.max(0, left));
      if (left <= 0) {
        clearInterval(redirectTimer);
        redirectTimer = null;
        window.location.assign(state.completion_url);
      }
    }, 1000);
  }
  return nodes;
}

function showDone(state) {
  replaceView(
    heading("Thank you! You have finished."),
    el("p", { text: "All your rounds are saved." }),
    ...completionBlock(state),
  );
}

function showDeclined(state) {
  replaceView(
    heading("Thank you for your time"),
    el("p", { text: "You chose not to take part, so the study ends here." }),
    ...completionBlock(state),
  );
}

// ---------------------------------------------------------------- game phases

function progressText(state) {
  const part = state.phase === "practice" ? "Practice" : state.phase === "block1" ? "Part 1 of 2" : "Part 2 of 2";
  const count = state.interaction && state.of ? "Interaction " + state.interaction + " of " + state.of : "";
  return part + (count ? " \u00b7 " + count : "");
}

function robotBadge(robot) {
  if (!robot) return null;
  return el(
    "span",
    { class: "robot-badge" },
    swatch(robot.color),
    robot.label,
  );
}

// Set through the CSSOM, which the Content-Security-Policy allows; a style attribute it blocks.
function swatch(color) {
  const node = el("span", { class: "swatch" });
  node.style.background = safeColor(color);
  return node;
}

// A colour from the server: accept only plain colour syntax.
function safeColor(c) {
  return typeof c === "string" && /^(#[0-9a-fA-F]{3,8}|[a-zA-Z]{3,20})$/.test(c) ? c : "#555";
}

function sealNote(digest) {
  if (!digest) return el("p", { class: "seal", id: "seal" });
  return el(
    "p",
    { class: "seal", id: "seal", title: digest },
    "The robot's plan for this round is sealed: ",
    el("code", { text: digest.slice(0, 8) + "\u2026" }),
  );
}

function showGame(state) {
  const key = state.phase + ":" + state.block + ":" + state.interaction;
  progressLine.hidden = false;
  progressLine.textContent = progressText(state);
  // The same interaction again (a poll while waiting): keep the participant's selection.
  if (current && current.key === key && !current.game.submitted()) {
    current.game.setWaiting(!!state.waiting);
    const seal = view.querySelector("#seal");
    if (seal) seal.replaceWith(sealNote(state.plan_digest));
    return;
  }
  const factory = GAMES[gameName];
  if (!factory) {
    showError("The game could not be loaded. Please reload the page.");
    return;
  }
  const titleText = state.phase === "practice" ? "Practice round" : "Interaction " + state.interaction + " of " + state.of;
  const area = el("div", { class: "game-area" });
  replaceView(
    el(
      "div",
      { class: "game-head" },
      heading(titleText),
      robotBadge(state.robot),
    ),
    state.phase === "practice"
      ? el("p", { class: "small", text: "Practice with a practice robot: not recorded as data." })
      : null,
    area,
    sealNote(state.plan_digest),
  );
  const shownAt = performance.now();
  let sent = null; // the body of the choice, reused as is if it has to be sent again
  const ctx = {
    state,
    robotColor: safeColor(state.robot && state.robot.color),
    robotLabel: (state.robot && state.robot.label) || "Robot",
    // Sends the choice; returns {result, state} or null after showing the error.
    async submit(choice) {
      clearError();
      if (!sent || JSON.stringify(sent.choice) !== JSON.stringify(choice)) {
        sent = {
          choice,
          body: Object.assign(
            { block: state.block, interaction: state.interaction },
            choice,
            { client_ms: Math.round(performance.now() - shownAt) },
          ),
        };
      }
      try {
        const answer = await api("POST", participantPath("/choices"), sent.body);
        stopPolling();
        setWaiting(null);
        return answer;
      } catch (err) {
        showError(err);
        if (err.status === 409) resync();
        else if (err.status === 503) schedulePoll();
        return null;
      }
    },
    next(nextState) {
      clearError();
      current = null;
      show(nextState);
    },
  };
  const game = factory(area, ctx);
  current = { key, game };
  game.setWaiting(!!state.waiting);
  game.focus();
}

// After a conflict, ask the server where the participant really is (the message stays).
async function resync() {
  try {
    const state = await api("GET", participantPath());
    current = null;
    show(state);
  } catch (err) {
    showError(err);
  }
}

// ---------------------------------------------------------------- entering the study

function entryParams() {
  let raw = null;
  try {
    raw = JSON.parse(document.getElementById("entry").textContent);
  } catch (_) {
    raw = null;
  }
  if (!raw || typeof raw !== "object") raw = Object.fromEntries(new URLSearchParams(location.search));
  const pick = (...keys) => {
    for (const k of keys) {
      const v = raw[k];
      if (typeof v === "string" && v !== "") return v;
    }
    return undefined;
  };
  return {
    prolific_pid: pick("PROLIFIC_PID", "prolific_pid"),
    study_id: pick("STUDY_ID", "study_id"),
    session_id: pick("SESSION_ID", "session_id"),
    label: pick("label"),
    bot: false,
  };
}

function loadSession() {
  try {
    const s = JSON.parse(localStorage.getItem(storageKey));
    return s && typeof s.participant === "string" && typeof s.token === "string" ? s : null;
  } catch (_) {
    return null;
  }
}

function saveSession(s) {
  try {
    localStorage.setItem(storageKey, JSON.stringify(s));
  } catch (_) {
    // Private browsing may refuse storage; the study still works until the page is reloaded.
  }
}

async function boot() {
  clearError();
  const entry = entryParams();
  const identity = entry.prolific_pid ? "pid:" + entry.prolific_pid : entry.label ? "label:" + entry.label : "";
  const stored = loadSession();
  // Reuse the stored participant unless the link names somebody else.
  if (stored && (!identity || stored.identity === identity)) {
    session = stored;
    try {
      show(await api("GET", participantPath()));
      return;
    } catch (err) {
      if (err.status !== 401 && err.status !== 404) throw err;
    }
  }
  session = null;
  const entered = await api("POST", "/api/studies/" + encodeURIComponent(study) + "/participants", entry);
  session = { participant: entered.participant, token: entered.token, identity };
  saveSession(session);
  show(entered.state);
}

function start() {
  boot().catch((err) => {
    showError(err);
    replaceView(
      heading("The study could not start"),
      el("p", { text: "Please try again in a moment." }),
      el("div", { class: "actions" }, button("Try again", start)),
    );
  });
}

// Enter moves on from a finished round even when the focus is not on the Next button.
document.addEventListener("keydown", (e) => {
  if (current && typeof current.game.key === "function") current.game.key(e);
});

start();
