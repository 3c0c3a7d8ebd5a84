// The feedback-collection page (paper §5.2): replays the plan's trials, sends each action as
// it starts and each press with its time on the trial's clock (seconds since the trial's
// start, from performance.now() / the key event's timeStamp).
"use strict";

const key = pageKey();
const headers = {"X-Participant-Key": key};
const canvas = document.getElementById("scene");
const status = document.getElementById("status");
const startButton = document.getElementById("start");
const buttons = [document.getElementById("plus"), document.getElementById("minus")];
const outbox = new Outbox(headers, showStatus);
const study = window.study = {outbox, trial: null, t0: null, presses: [], sessions: []};
let size = 5, lastLabel = 0, lastLabelAt = -1;

study.clock = () => (performance.now() - study.t0) / 1000;

function showStatus() {
  const sent = study.presses.length;
  const acked = study.presses.filter((p) => outbox.acked.includes(p.id)).length;
  let text = sent ? `presses: ${sent}, ${acked} saved` : "";
  if (outbox.offline) text += " — waiting for the server…";
  if (outbox.errors.length) text += " — error: " + outbox.errors[outbox.errors.length - 1];
  status.textContent = text;
  status.className = outbox.errors.length ? "status error" : "status";
}

function press(value, timeStamp) {
  if (!study.trial || study.t0 === null) return;
  const t = Math.round(Math.max(timeStamp - study.t0, 0)) / 1000;
  const body = {id: newId(), trial: study.trial, t, value};
  study.presses.push(Object.assign({session: study.session}, body)); lastLabel = value; lastLabelAt = performance.now();
  outbox.push("/api/presses", body);
}

document.addEventListener("keydown", (ev) => {
  if (ev.repeat) return;
  if (["ArrowUp", "+", "="].includes(ev.key)) { press(1, ev.timeStamp); ev.preventDefault(); }
  if (["ArrowDown", "-", "_"].includes(ev.key)) { press(-1, ev.timeStamp); ev.preventDefault(); }
});
buttons[0].addEventListener("pointerdown", (ev) => press(1, ev.timeStamp));
buttons[1].addEventListener("pointerdown", (ev) => press(-1, ev.timeStamp));

function caption(s) { return s.session === "practice" ? "Practice" : "Trial " + s.session; }

function play(s) {
  return new Promise((done) => {
    let sent = -1;
    const tick = () => {
      const t = study.clock(), at = stepAt(s.steps, t);
      while (sent + 1 < s.steps.length && t >= s.steps[sent + 1].t_start) {
        sent += 1;
        const step = s.steps[sent];
        outbox.push("/api/actions", {trial: study.trial, step: sent, state: step.state,
          action: step.action, t_start: Math.round(t * 1e6) / 1e6, duration: step.duration});
      }
      const fresh = performance.now() - lastLabelAt < 400 ? lastLabel : 0;
      if (at === null) { drawScene(canvas, size, null, 0, 0, caption(s) + ": done"); done(); return; }
      drawScene(canvas, size, at.step, at.progress, fresh,
                caption(s) + (at.k >= 0 ? ": " + ACTION_NAMES[at.step.action] : ""));
      setTimeout(tick, 8);
    };
    tick();
  });
}

async function runTrial(s) {
  startButton.disabled = true; study.ready = null; study.starting = true;
  clearTimeout(study.recheck);
  const trial = newId();
  const r = await outbox.push("/api/trials", {id: trial, session: s.session});
  study.starting = false;
  if (!r.ok) {  // e.g. a trial of this participant runs in another tab
    study.refused = r.data.error || ("HTTP " + r.status);
    next();
    return;
  }
  study.refused = null;
  study.trial = trial; study.t0 = performance.now(); study.session = s.session;
  buttons.forEach((b) => { b.disabled = false; });
  await play(s);
  study.trial = null;  // presses from now on belong to no trial
  buttons.forEach((b) => { b.disabled = true; });
  await outbox.push(`/api/trials/${trial}/finish`, {id: trial});
  study.sessions.push(s.session);
  next();
}

function notice(text) {
  const box = document.getElementById("notice");
  box.textContent = text; box.hidden = !text;
}

const label = (s) => (s.session === "practice" ? "the practice trial" : "trial " + s.session);

// Show the next trial of the plan, fetched afresh and again every few seconds while the page
// waits (another tab or the researcher may change it).  A trial running elsewhere blocks
// this page until it stops; an interrupted one is reported, and the page goes on with the
// next new trial.
async function next() {
  clearTimeout(study.recheck);
  let plan;
  try {
    const data = await getJson("/api/plan", headers);
    plan = data.sessions; study.participant = data.participant;
  } catch (e) {  // a wrong key stops here; a server that is down is asked again
    status.textContent = "error: " + e.message; status.className = "status error";
    if (e instanceof TypeError) study.recheck = setTimeout(next, 1000);
    return;
  }
  if (study.starting || study.trial !== null) return;  // Start was pressed meanwhile
  study.ready = null;
  startButton.disabled = true;
  const running = plan.find((x) => x.status === "running");
  if (running) {
    study.blocked = running.session;
    const what = label(running);
    notice((study.refused ? "Could not start: " + study.refused + ". " : "")
           + `${what[0].toUpperCase() + what.slice(1)} is running in another tab or window `
           + "of yours. Go on there, or close it: this page waits until that trial has stopped.");
    study.recheck = setTimeout(next, 1000);
    return;
  }
  if (study.blocked) study.refused = null;  // the trial that blocked this page has stopped
  study.blocked = null;
  const refused = study.refused;
  study.refused = null;
  const lost = plan.filter((x) => x.status === "interrupted").map(label), many = lost.length > 1;
  const lostText = lost.join(", ");
  notice((refused ? "Could not start: " + refused + ". " : "")
         + (lost.length ? `${lostText[0].toUpperCase() + lostText.slice(1)} `
           + `${many ? "were" : "was"} interrupted (the page was closed or reloaded while `
           + `${many ? "they" : "it"} ran). What you pressed is kept; the researcher can reset `
           + `${many ? "them" : "it"} so that you can do ${many ? "them" : "it"} again.` : ""));
  const s = plan.find((x) => x.status === "new");
  if (!s) {
    document.getElementById("trial-name").innerHTML = "<b>All trials done. Thank you!</b>";
    document.getElementById("oracle-link").href = "/oracle?key=" + encodeURIComponent(key);
    document.getElementById("next").hidden = false;
    study.done = true;
    return;
  }
  const n = plan.filter((x) => x.session !== "practice").length;
  document.getElementById("trial-name").innerHTML = s.session === "practice"
    ? "<b>Practice trial</b> (not recorded as data)" : `<b>Trial ${s.session}</b> of ${n}`;
  drawScene(canvas, size, s.steps[0], 0, 0, caption(s) + ": press Start");
  startButton.disabled = false;
  startButton.onclick = () => runTrial(s);
  study.ready = s.session;
  study.recheck = setTimeout(next, 3000);
}

next();
