// Shared by the study app's pages: ids, the request outbox (retries until acknowledged),
// and drawing the catching task on a canvas.  No libraries, no build step.
"use strict";

function newId() {
  if (window.crypto && crypto.randomUUID) return crypto.randomUUID();
  return Array.from({length: 4}, () => Math.random().toString(36).slice(2, 10)).join("-");
}

// POST `body` as JSON; resolves to {ok, status, data}; a network error gives status 0.
async function post(path, body, headers) {
  try {
    const r = await fetch(path, {method: "POST", body: JSON.stringify(body),
      headers: Object.assign({"Content-Type": "application/json"}, headers || {})});
    return {ok: r.ok, status: r.status, data: await r.json().catch(() => ({}))};
  } catch (e) {
    return {ok: false, status: 0, data: {error: "server unreachable"}};
  }
}

// Requests sent in order, one at a time; a request the server did not answer (or answered
// with 5xx) is sent again with the same body (the same client id), so it is stored once.
class Outbox {
  constructor(headers, onChange) {
    this.headers = headers; this.queue = []; this.acked = []; this.errors = [];
    this.onChange = onChange || (() => {}); this.running = false; this.offline = false;
  }
  push(path, body) {
    return new Promise((resolve) => {
      this.queue.push({path, body, resolve}); this.onChange(this); this.run();
    });
  }
  pending() { return this.queue.length; }
  async run() {
    if (this.running) return;
    this.running = true;
    while (this.queue.length) {
      const item = this.queue[0];
      const r = await post(item.path, item.body, this.headers);
      if (r.status === 0 || r.status >= 500) {
        this.offline = true; this.onChange(this);
        await new Promise((ok) => setTimeout(ok, 250));
        continue;
      }
      this.offline = false; this.queue.shift();
      if (r.ok) this.acked.push(item.body.id); else this.errors.push(r.data.error || r.status);
      item.resolve(r); this.onChange(this);
    }
    this.running = false;
  }
}

function pageKey() { return new URLSearchParams(location.search).get("key") || ""; }

async function getJson(path, headers) {
  const r = await fetch(path, {headers});
  const data = await r.json().catch(() => ({}));
  if (!r.ok) throw new Error(data.error || ("HTTP " + r.status));
  return data;
}

// Draw the workspace: a size x size grid seen from above (far edge on top), the Sphero
// (orange), the cup on the arm moving from `step.arm` to `step.arm_after` (progress 0..1);
// during a catch the cup is lowered (a filled ring).  `label` is +1 / -1 / 0.
function drawScene(canvas, size, step, progress, label, caption) {
  const ctx = canvas.getContext("2d"), w = canvas.width, h = canvas.height;
  const cell = Math.min(w, h - 40) / size, ox = (w - cell * size) / 2, oy = 30;
  ctx.clearRect(0, 0, w, h);
  ctx.strokeStyle = "#b8c0cc"; ctx.lineWidth = 1;
  for (let i = 0; i <= size; i++) {
    ctx.beginPath(); ctx.moveTo(ox + i * cell, oy); ctx.lineTo(ox + i * cell, oy + size * cell);
    ctx.stroke(); ctx.beginPath(); ctx.moveTo(ox, oy + i * cell);
    ctx.lineTo(ox + size * cell, oy + i * cell); ctx.stroke();
  }
  const at = (x, y) => [ox + (x + 0.5) * cell, oy + (size - 1 - y + 0.5) * cell];
  ctx.fillStyle = "#4a5468"; ctx.fillRect(ox + (size / 2 - 0.5) * cell, oy + size * cell, cell, 8);
  if (step) {
    const [sx, sy] = at(step.sphero[0], step.sphero[1]);
    ctx.fillStyle = "#f08a24"; ctx.beginPath(); ctx.arc(sx, sy, cell * 0.22, 0, 2 * Math.PI);
    ctx.fill();
    const p = Math.min(Math.max(progress, 0), 1);
    const x = step.arm[0] + (step.arm_after[0] - step.arm[0]) * p;
    const y = step.arm[1] + (step.arm_after[1] - step.arm[1]) * p;
    const [cx, cy] = at(x, y);
    ctx.strokeStyle = "#2f5fb3"; ctx.lineWidth = 6;
    ctx.beginPath(); ctx.arc(cx, cy, cell * 0.34, 0, 2 * Math.PI); ctx.stroke();
    if (step.action === 0) {
      ctx.fillStyle = "rgba(47,95,179," + (0.25 + 0.5 * Math.sin(Math.PI * p)) + ")";
      ctx.beginPath(); ctx.arc(cx, cy, cell * 0.34, 0, 2 * Math.PI); ctx.fill();
    }
  }
  ctx.font = "bold 15px system-ui"; ctx.fillStyle = "#1d2330"; ctx.textAlign = "left";
  ctx.fillText(caption || "", 8, 20);
  if (label) {
    ctx.font = "bold 26px system-ui"; ctx.textAlign = "right";
    ctx.fillStyle = label > 0 ? "#2e8b57" : "#c0392b";
    ctx.fillText(label > 0 ? "+1" : "\u22121", w - 10, 24);
  }
}

const ACTION_NAMES = ["catch", "forward", "backward", "left", "right"];

// The step being played at trial time t (s), its index and progress; null after the end.
function stepAt(steps, t) {
  for (let k = steps.length - 1; k >= 0; k--) {
    if (t >= steps[k].t_start) {
      const s = steps[k];
      if (k === steps.length - 1 && t > s.t_start + s.duration) return null;
      return {k, step: s, progress: (t - s.t_start) / s.duration};
    }
  }
  return {k: -1, step: steps[0], progress: 0};
}
