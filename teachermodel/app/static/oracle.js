// The oracle-modification page (paper §5.1.2): the sliders' values go to the server, which
// runs the §4b simulated teacher on a replayed trajectory and returns its labels; the page
// only draws them at their times.  Every slider change is logged with its time.  The
// sliders' ranges, and the values they start at (the saved self-report, else the perfect
// teacher), come from the server (/api/oracle).
"use strict";

const NAMES = ["frequency", "delay", "strictness", "bias", "accuracy"];
const key = pageKey();
const headers = {"X-Participant-Key": key};
const canvas = document.getElementById("scene");
const status = document.getElementById("status");
const saveButton = document.getElementById("save");
function say(text, error) { status.textContent = text; status.className = error ? "status error" : "status"; }
const outbox = new Outbox(headers, () => {
  if (outbox.errors.length) say("error: " + outbox.errors[outbox.errors.length - 1], true);
});
const t0 = performance.now();
const oracle = window.oracle = {outbox, replays: 0, saved: false, labelsShown: 0};
let replay = 0, generation = 0;

function values() {
  const out = {};
  for (const n of NAMES) out[n] = Number(document.getElementById("s-" + n).value);
  return out;
}

function show() {
  for (const n of NAMES) {
    const v = Number(document.getElementById("s-" + n).value);
    document.getElementById("v-" + n).textContent = n === "delay" ? v.toFixed(2) + " s"
                                                                  : v.toFixed(2);
  }
}

for (const n of NAMES) {
  const input = document.getElementById("s-" + n);
  input.addEventListener("input", show);
  input.addEventListener("change", () => {
    outbox.push("/api/slider-events", {id: newId(), t: (performance.now() - t0) / 1000,
      attribute: n, value: Number(input.value)});
    if (oracle.saved || oracle.restored) say("Changed since your last save: press Save to keep these values.");
    oracle.saved = false;
    loop();  // replay at once with the new values
  });
}

async function loop() {
  const mine = ++generation;
  while (mine === generation) {
    const r = await post("/api/oracle/replay", {attributes: values(), replay: replay++}, headers);
    if (r.status === 0 || r.status >= 500) { await new Promise((ok) => setTimeout(ok, 500)); continue; }
    if (!r.ok) { say("error: " + (r.data.error || r.status), true); return; }
    oracle.replays += 1;
    await play(r.data, mine);
  }
}

function play(data, mine) {
  return new Promise((done) => {
    const start = performance.now(), steps = data.steps, last = steps[steps.length - 1];
    const end = Math.max(last.t_start + last.duration,
                         ...data.labels.map((l) => l.t + 0.4));
    const tick = () => {
      if (mine !== generation) { done(); return; }
      const t = (performance.now() - start) / 1000;
      if (t > end) { done(); return; }
      const at = stepAt(steps, t) || {k: steps.length - 1, step: last, progress: 1};
      const shown = data.labels.filter((l) => t >= l.t && t < l.t + 0.4);
      const label = shown.length ? shown[shown.length - 1].value : 0;
      if (label) oracle.labelsShown += 1;
      drawScene(canvas, 5, at.step, at.progress, label,
                "Replay " + oracle.replays + (at.k >= 0 ? ": " + ACTION_NAMES[at.step.action] : ""));
      requestAnimationFrame(tick);
    };
    tick();
  });
}

saveButton.addEventListener("click", async () => {
  const r = await outbox.push("/api/self-report", Object.assign({id: newId()}, values()));
  if (r.ok) { oracle.saved = true; say("Saved. Thank you!"); }
});

getJson("/api/oracle", headers).then((data) => {
  const from = data.saved || data.start;
  for (const n of NAMES) {
    const input = document.getElementById("s-" + n), range = data.ranges[n];
    input.min = range.min; input.max = range.max; input.step = range.step;
    input.value = from[n]; input.disabled = false;
  }
  oracle.ranges = data.ranges; oracle.restored = data.saved !== null;
  saveButton.disabled = false;
  if (oracle.restored) say("Your saved values are shown: move a slider to change them, then press Save again.");
  show();
  loop();
}).catch((e) => {
  say("error: " + e.message + ". Ask the researcher for your link to this page.", true);
  drawScene(canvas, 5, null, 0, 0, "This page cannot start: see the message.");
});
