// The dashboard: polls the service's public API every POLL_MS and redraws what changed. Polling rather than
// server-sent events: the service runs several uvicorn workers over one store (SQLite has no change feed), so a
// push channel would itself be a poll of the store inside each worker, held open per browser; a GET of a few
// hundred bytes per view every few seconds survives restarts and proxies and holds no server state. The page
// polls only while it is visible.

import { get, items, reason } from "./api.js";
import { spectrum, timeline } from "./charts.js";
import { REGIMES, ago, chip, facts, note, num, regimeColour, regimeWord, time } from "./format.js";

const POLL_MS = 5000;
const HISTORY_ROWS = 500;
const $ = (id) => document.getElementById(id);
const charts = {};
let selected = null;
let assetsSeen = [];

function legend() {
  $("legend").replaceChildren(...REGIMES.map((g) => {
    const li = document.createElement("li");
    li.append(chip(g));
    return li;
  }));
}

function problem(res, what) {
  if (res.missing) return `${what}: this service has no such route (HTTP ${res.status}).`;
  return `${what}: ${res.error}.`;
}

function renderService(meta, ready) {
  const el = $("service");
  if (!meta.ok) {
    el.textContent = "service unreachable";
    el.dataset.state = "down";
    return;
  }
  const words = [`${meta.data.name} ${meta.data.version}`];
  words.push(ready.ok ? "ready" : `not ready: ${reason(ready.data) || ready.error}`);
  el.textContent = words.join(" · ");
  el.dataset.state = ready.ok ? "up" : "degraded";
}

// ---- assets ------------------------------------------------------------------------------------------------

function assetRow(a) {
  const li = document.createElement("li");
  const button = document.createElement("button");
  button.type = "button";
  button.className = "asset";
  button.dataset.asset = a.id;
  if (a.id === selected) button.setAttribute("aria-current", "true");
  button.style.setProperty("--accent", regimeColour(a.regime));
  const name = document.createElement("span");
  name.className = "asset-name";
  name.textContent = a.id;
  const when = document.createElement("span");
  when.className = "asset-when";
  when.textContent = a.time ? `last window ${ago(a.time)}` : "no window yet";
  button.append(name, a.regime ? chip(a.regime, a.status !== "classified" ? a.status : "") : chip("unknown", "no data"), when);
  button.addEventListener("click", () => { location.hash = `asset=${encodeURIComponent(a.id)}`; });
  li.append(button);
  return li;
}

function renderAssets(res) {
  const list = $("assets");
  if (!res.ok) {
    list.replaceChildren();
    note($("assets-note"), res.missing
      ? "This service keeps no asset history (GET /v1/assets is not one of its routes): it classifies windows only."
      : problem(res, "Assets"));
    assetsSeen = [];
    return;
  }
  assetsSeen = items(res.data, "assets", "items").map(assetSummary);
  note($("assets-note"), assetsSeen.length ? "" : "The store holds no assets yet. Classify a window with an "
    + "asset_id (POST /v1/classify) or register one (PUT /v1/assets/{id}) and it appears here.");
  list.replaceChildren(...assetsSeen.map(assetRow));
  if (selected === null && assetsSeen.length) selected = assetsSeen[0].id;
}

// An asset as the list and the detail read it, from GET /v1/assets or /v1/assets/{id}.
function assetSummary(a) {
  const latest = a.latest || a.last || {};
  return {
    id: a.id || a.asset_id, regime: a.regime || latest.regime || latest.label, status: a.status || latest.status,
    time: a.time || latest.time || a.last_time, raw: a,
  };
}

// ---- one asset -----------------------------------------------------------------------------------------------

async function renderDetail() {
  const panel = $("detail");
  if (selected === null || !assetsSeen.some((a) => a.id === selected)) {
    panel.hidden = true;
    return;
  }
  panel.hidden = false;
  const id = encodeURIComponent(selected);
  const [one, history, spec] = await Promise.all([get(`/v1/assets/${id}`), get(`/v1/assets/${id}/history?limit=${HISTORY_ROWS}`),
    get(`/v1/assets/${id}/spectrum`)]);
  $("detail-h").textContent = selected;
  const a = one.ok ? one.data : {};
  const s = assetSummary({ id: selected, ...a });
  $("detail-regime").replaceChildren(s.regime ? chip(s.regime, s.status) : chip("unknown", "no windows yet"));
  const verdict = a.verdict || {};
  const change = a.last_regime_change;
  facts($("detail-facts"), [
    ["Last window", s.time ? `${time(s.time)} (${ago(s.time)})` : ""],
    ["Verdict", verdict.windows ? `${regimeWord(verdict.regime)} over the last ${verdict.windows} windows`
      + (verdict.share !== null && verdict.share !== undefined ? ` (${Math.round(100 * verdict.share)} % of the classified)`
        : " (none classified)") : ""],
    ["Last regime change", change ? `${time(change.time)} (${ago(change.time)}), ${regimeWord(change.from)} → `
      + `${regimeWord(change.to)}` : verdict.windows ? "none in the stored history" : ""],
    ["Machine", (a.spec && a.spec.preset) || a.preset || ""],
    ["Model version", (a.latest && a.latest.model_version) || ""],
  ]);
  renderTimeline(history);
  renderSpectrum(spec);
}

function renderTimeline(res) {
  const rows = res.ok ? items(res.data, "items", "history", "rows") : [];
  const points = rows.map((r) => ({ time: r.time, regime: r.regime || r.label })).filter((r) => r.time)
    .sort((p, q) => new Date(p.time) - new Date(q.time));
  note($("timeline-note"), !res.ok ? problem(res, "History") : points.length ? "" : "No classified windows yet.");
  $("timeline").hidden = !points.length;
  if (!points.length) return;
  charts.timeline = charts.timeline || timeline($("timeline"));
  charts.timeline.update(points);
}

// The decisive lines of a stored spectrum (monitor.store.history.spectrum_of): the fundamental and each
// f_s ± r·f_mesh line the features measured, the one the reported period rests on flagged, and the noise floor.
function decisiveLines(lines) {
  const out = [];
  if (!lines) return { marks: out, floorDb: null };
  if (Number.isFinite(lines.fundamental_hz)) out.push({ name: "f_s", freq_hz: lines.fundamental_hz, level_db: 0, key: true });
  for (const s of lines.sidebands || []) {
    out.push({ name: `f_s ${s.side === "+" ? "+" : "−"} ${ratioText(s.ratio)}f_m`, freq_hz: s.freq_hz, level_db: s.level_db,
      key: Boolean(s.period) });
  }
  const floorDb = Number.isFinite(lines.noise_floor_db) ? lines.noise_floor_db : null;
  return { marks: out.filter((l) => Number.isFinite(l.freq_hz)).sort((a, b) => a.freq_hz - b.freq_hz), floorDb };
}

// r as the features name it (1/4, 1/3, 1/2, 2/3, 1, 2).
function ratioText(r) {
  for (const q of [1, 2, 3, 4, 5, 6]) {
    const p = Math.round(r * q);
    if (Math.abs(p / q - r) < 1e-6) return q === 1 ? (p === 1 ? "" : `${p}`) : `${p}/${q}`;
  }
  return num(r, 3);
}

function renderSpectrum(res) {
  const ok = res.ok && res.data && Array.isArray(res.data.freq_hz) && res.data.freq_hz.length > 1;
  note($("spectrum-note"), ok ? "" : res.ok || res.missing ? "No spectrum stored for this asset yet."
    : problem(res, "Spectrum"));
  $("spectrum").hidden = !ok;
  const table = $("lines");
  $("lines-details").hidden = true;
  if (!ok) return;
  const { marks, floorDb } = decisiveLines(res.data.lines);
  charts.spectrum = charts.spectrum || spectrum($("spectrum"));
  charts.spectrum.update(`${selected} ${res.data.time}`, res.data.freq_hz, res.data.level_db, marks, floorDb);
  table.tBodies[0].replaceChildren(...marks.map((l) => {
    const tr = document.createElement("tr");
    if (l.key) tr.className = "key";
    const above = Number.isFinite(l.level_db) && floorDb !== null ? `${num(l.level_db - floorDb, 3)} dB` : "—";
    for (const text of [l.name + (l.key && l.name !== "f_s" ? " (the period's line)" : ""), `${num(l.freq_hz, 5)} Hz`,
      Number.isFinite(l.level_db) ? `${num(l.level_db, 3)} dB` : "—", above]) {
      const td = document.createElement("td");
      td.textContent = text;
      tr.append(td);
    }
    return tr;
  }));
  $("lines-details").hidden = !marks.length;
  const key = marks.find((l) => l.key && l.name !== "f_s");
  $("lines-summary").textContent = `The ${marks.length} measured lines` + (key ? `; the period's line ${key.name} at `
    + `${num(key.freq_hz, 5)} Hz` + (Number.isFinite(key.level_db) && floorDb !== null
      ? `, ${num(key.level_db - floorDb, 3)} dB above the noise floor` : "") : "");
}

// ---- model, jobs, findings -----------------------------------------------------------------------------------

function renderModel(res) {
  if (!res.ok) {
    note($("model-note"), res.missing ? "This service has no model registry (GET /v1/models is not one of its "
      + "routes); /v2/health/ready above says whether its model is loaded." : problem(res, "Models"));
    facts($("model"), []);
    $("card-details").hidden = true;
    return;
  }
  const models = items(res.data, "models", "items");
  const active = models.find((m) => m.active) || models.find((m) => m.id === res.data.active) || null;
  note($("model-note"), active ? "" : models.length ? "No model is active." : "No model is registered.");
  if (!active) {
    facts($("model"), []);
    $("card-details").hidden = true;
    return;
  }
  const card = active.card || {};
  const cv = (card.metrics && card.metrics.cv) || {};
  facts($("model"), [
    ["Name", active.name], ["Version", active.id || active.version],
    ["Estimator", card.estimator], ["Classes", (card.classes || []).map(regimeWord).join(", ")],
    ["Window", card.window_s !== undefined ? `${card.window_s} s at ${num(card.sample_rate_hz, 4)} Hz` : ""],
    ["Cross-validated macro F1", cv.macro_f1_mean !== undefined
      ? `${num(cv.macro_f1_mean)} ± ${num(cv.macro_f1_std, 2)} (${cv.folds} folds)` : ""],
    ["Activated", active.activated_at ? time(active.activated_at) : ""],
  ]);
  const m = card.metrics || {};
  facts($("card"), [
    ["Model", card.model], ["Abstains below", card.min_probability !== undefined ? `p = ${card.min_probability}` : ""],
    ["Features", (card.features || []).length || ""],
    ["Training windows", m.windows !== undefined ? `${m.windows} from ${m.points} operating points` : ""],
    ["Per class", m.windows_per_class ? Object.entries(m.windows_per_class).map(([k, v]) => `${regimeWord(k)} ${v}`).join(", ") : ""],
    ["Dataset", card.dataset], ["Dataset hash", card.dataset_hash ? card.dataset_hash.slice(0, 16) : ""],
    ["Model hash", card.model_hash ? card.model_hash.slice(0, 16) : ""], ["Seed", card.seed],
    ["Libraries", card.libraries ? Object.entries(card.libraries).map(([k, v]) => `${k} ${v}`).join(", ") : ""],
  ]);
  $("card-details").hidden = false;
}

function jobRow(j) {
  const li = document.createElement("li");
  li.className = "job";
  li.dataset.state = j.state;
  const head = document.createElement("div");
  head.className = "job-head";
  const title = document.createElement("span");
  title.className = "job-title";
  title.textContent = `${j.kind} ${String(j.id).slice(0, 8)}`;
  const st = document.createElement("span");
  st.className = "job-state";
  st.textContent = j.state;
  head.append(title, st);
  const bar = document.createElement("progress");
  bar.max = 1;
  bar.value = Number(j.progress) || 0;
  bar.setAttribute("aria-label", `job ${j.id} progress`);
  const pct = document.createElement("span");
  pct.className = "job-pct";
  pct.textContent = `${Math.round(100 * (Number(j.progress) || 0))} %`;
  const when = document.createElement("div");
  when.className = "job-when";
  when.textContent = j.finished_at ? `finished ${ago(j.finished_at)}` : j.started_at ? `started ${ago(j.started_at)}`
    : j.created_at ? `queued ${ago(j.created_at)}` : "";
  li.append(head, bar, pct, when);
  if (j.error) {
    const err = document.createElement("p");
    err.className = "job-error";
    err.textContent = j.error;
    li.append(err);
  }
  if (j.log_tail) {
    const d = document.createElement("details");
    const s = document.createElement("summary");
    s.textContent = "log tail";
    const pre = document.createElement("pre");
    pre.textContent = j.log_tail;
    d.append(s, pre);
    li.append(d);
  }
  return li;
}

function renderJobs(res) {
  const list = $("jobs");
  if (!res.ok) {
    list.replaceChildren();
    note($("jobs-note"), res.missing ? "This service runs no jobs (GET /v1/jobs is not one of its routes)."
      : problem(res, "Jobs"));
    return;
  }
  const jobs = items(res.data, "jobs", "items");
  note($("jobs-note"), jobs.length ? "" : "No dataset or training jobs.");
  list.replaceChildren(...jobs.map(jobRow));
}

// Findings (issue 22) are shown only when the service has them: no route or none yet, no panel.
function renderFindings(res) {
  const found = res.ok ? items(res.data, "findings", "items") : [];
  $("findings-panel").hidden = !found.length;
  $("findings").replaceChildren(...found.map((f) => {
    const li = document.createElement("li");
    const h = document.createElement("strong");
    h.textContent = [f.asset_id, f.title || f.kind || f.code].filter(Boolean).join(": ");
    const p = document.createElement("span");
    p.textContent = ` ${f.message || f.summary || ""} ${f.time ? `(${time(f.time)})` : ""}`;
    li.append(h, p);
    return li;
  }));
}

// ---- the loop --------------------------------------------------------------------------------------------------

let failures = 0;

async function refresh() {
  const [meta, ready, assets, models, jobs, findings] = await Promise.all(
    ["/v2", "/v2/health/ready", "/v1/assets", "/v1/models", "/v1/jobs", "/v1/findings"].map(get));
  renderService(meta, ready);
  renderAssets(assets);
  await renderDetail();
  renderModel(models);
  renderJobs(jobs);
  renderFindings(findings);
  failures = meta.ok ? 0 : failures + 1;
  const live = $("live");
  live.textContent = meta.ok ? `updated ${new Date().toLocaleTimeString([], { hour12: false })}`
    : `no answer from the service (${failures} polls)`;
  document.body.dataset.loaded = "true";
}

function fromHash() {
  const m = /asset=([^&]+)/.exec(location.hash);
  if (m) selected = decodeURIComponent(m[1]);
}

async function loop() {
  if (!document.hidden) {
    try {
      await refresh();
    } catch (e) {
      $("live").textContent = `page error: ${e.message}`;
      console.error(e);
    }
  }
  setTimeout(loop, POLL_MS);
}

legend();
fromHash();
$("poll-note").textContent = `Live: polls the service every ${POLL_MS / 1000} s while this tab is visible.`;
window.addEventListener("hashchange", () => { fromHash(); refresh(); });
document.addEventListener("visibilitychange", () => { if (!document.hidden) refresh(); });
loop();
