// The researcher page: participants, progress, §4a statistics so far, self-report next to
// the posterior (the paper's Figure 5), export.  Needs the token printed by `teachermodel app`.
"use strict";

const params = new URLSearchParams(location.search);
if (params.get("token")) sessionStorage.setItem("token", params.get("token"));
const headers = {"Authorization": "Bearer " + (sessionStorage.getItem("token") || "")};
const status = document.getElementById("status");
const esc = (text) => String(text).replace(/[&<>"']/g, (c) => `&#${c.charCodeAt(0)};`);

function say(text, error) { status.textContent = text; status.className = error ? "status error" : "status"; }
const fmt = (v) => (v === null || v === undefined ? "–" : Number(v).toFixed(2));

let refreshFailed = false;
async function refresh() {
  let data;
  try { data = await getJson("/api/researcher/overview", headers); }
  catch (e) { say("error: " + e.message, true); refreshFailed = true; return; }
  if (refreshFailed) { say(""); refreshFailed = false; }  // e.g. the server was restarted
  window.overview = data;
  document.getElementById("new-participant").pattern = data.participant_pattern;
  const a = data.attributes;
  const head = ["participant", "pages", "trials", "presses", "slider moves",
    ...a.map((x) => `${x}<br><small>§4a · self · post.</small>`)];
  document.querySelector("#participants thead").innerHTML =
    "<tr>" + head.map((h) => `<th>${h}</th>`).join("") + "</tr>";
  document.querySelector("#participants tbody").innerHTML = data.participants.map((p) => {
    const k = encodeURIComponent(p.key);
    const trials = p.trials.map((t) => t.status === "interrupted"
      ? `${esc(t.session)} interrupted <button class="reset" data-participant="${esc(p.participant)}" data-session="${esc(t.session)}">reset</button>`
      : `${esc(t.session)} ${t.status === "finished" ? "done" : esc(t.status)}`);
    const cells = [esc(p.participant),
      `<a href="/feedback?key=${k}" target="_blank">feedback</a> · <a href="/oracle?key=${k}" target="_blank">sliders</a>`,
      `${p.trials_finished}/${p.trials_started}` + (p.resets ? ` (${p.resets} reset)` : "")
        + (trials.length ? "<br><small>" + trials.join(" · ") + "</small>" : ""),
      p.presses, p.slider_moves,
      ...a.map((x) => [fmt(p.extracted && p.extracted[x]), fmt(p.self_report && p.self_report[x]),
                       fmt(p.posterior && p.posterior[x][0])].join(" · "))];
    return "<tr>" + cells.map((c) => `<td>${c}</td>`).join("") + "</tr>";
  }).join("");
  document.getElementById("figure-note").textContent = data.posterior_file
    ? "Per participant: the posterior mean and 90% interval (blue) from " + data.posterior_file
      + ", the self-report (orange dot) and the §4a value (grey cross)."
    : "No posterior file yet (run teachermodel fit STUDY_DIR --out STUDY_DIR/posterior.nc after "
      + "exporting): showing the self-report (orange dot) and the §4a value (grey cross).";
  drawCharts(data);
}

function drawCharts(data) {
  const box = document.getElementById("charts");
  box.innerHTML = "";
  for (const attr of data.attributes) {
    const c = document.createElement("canvas");
    c.width = 300; c.height = 60 + 22 * Math.max(data.participants.length, 1);
    box.appendChild(c);
    const ctx = c.getContext("2d"), left = 70, right = c.width - 14, top = 34;
    const axisMax = data.ranges[attr].max;
    const x = (v) => left + (right - left) * Math.min(Math.max(v / axisMax, 0), 1);
    ctx.font = "bold 13px system-ui"; ctx.fillStyle = "#1d2330"; ctx.fillText(attr, 8, 16);
    ctx.font = "11px system-ui"; ctx.strokeStyle = "#b8c0cc";
    for (let i = 0; i <= 4; i++) {
      const v = axisMax * i / 4;
      ctx.beginPath(); ctx.moveTo(x(v), top - 6); ctx.lineTo(x(v), c.height - 10); ctx.stroke();
      ctx.fillStyle = "#4a5468"; ctx.textAlign = "center";
      ctx.fillText(String(Number(v.toPrecision(3))), x(v), top - 10);
    }
    data.participants.forEach((p, i) => {
      const y = top + 12 + 22 * i;
      ctx.textAlign = "left"; ctx.fillStyle = "#1d2330"; ctx.fillText(p.participant, 8, y + 4);
      if (p.posterior) {
        const [m, lo, hi] = p.posterior[attr];
        ctx.strokeStyle = "#2f5fb3"; ctx.lineWidth = 3;
        ctx.beginPath(); ctx.moveTo(x(lo), y); ctx.lineTo(x(hi), y); ctx.stroke();
        ctx.fillStyle = "#2f5fb3"; ctx.fillRect(x(m) - 3, y - 6, 6, 12); ctx.lineWidth = 1;
      }
      const e = p.extracted && p.extracted[attr];
      if (e !== null && e !== undefined) {
        ctx.strokeStyle = "#6b7280"; ctx.lineWidth = 2; ctx.beginPath();
        ctx.moveTo(x(e) - 4, y - 4); ctx.lineTo(x(e) + 4, y + 4);
        ctx.moveTo(x(e) + 4, y - 4); ctx.lineTo(x(e) - 4, y + 4); ctx.stroke(); ctx.lineWidth = 1;
      }
      if (p.self_report) {
        ctx.fillStyle = "#f08a24"; ctx.beginPath();
        ctx.arc(x(p.self_report[attr]), y, 5, 0, 2 * Math.PI); ctx.fill();
      }
    });
  }
}

document.getElementById("add-form").addEventListener("submit", async (ev) => {
  ev.preventDefault();
  const id = document.getElementById("new-participant").value.trim();
  const r = await post("/api/researcher/participants", {participant: id}, headers);
  if (!r.ok) { say("error: " + r.data.error, true); return; }
  const same = r.data.participant === id ? "" : ` (the id ${id} differs only in case)`;
  say(`participant ${r.data.participant}${same}: feedback page /feedback?key=${r.data.key}`);
  refresh();
});

document.querySelector("#participants tbody").addEventListener("click", async (ev) => {
  const b = ev.target.closest("button.reset");
  if (!b) return;
  const body = {participant: b.dataset.participant, session: b.dataset.session};
  const r = await post("/api/researcher/trials/reset", body, headers);
  if (!r.ok) { say("error: " + r.data.error, true); return; }
  say(`${r.data.participant}'s trial ${r.data.session} was reset: they can do it again; its `
      + `${r.data.presses} presses stay in the database as ${r.data.renamed}`);
  refresh();
});

document.getElementById("export").addEventListener("click", async () => {
  const r = await post("/api/researcher/export", {}, headers);
  if (!r.ok) { say("error: " + r.data.error, true); return; }
  say(`exported ${r.data.actions} actions, ${r.data.presses} presses, ${r.data.trials} trials `
      + `(${r.data.incomplete} incomplete, ${r.data.reset} reset: not exported) into `
      + r.data.directory);
});

refresh();
setInterval(refresh, 5000);
