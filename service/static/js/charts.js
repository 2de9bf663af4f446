// The two charts, drawn with uPlot (vendored: /dashboard/vendor/uplot-1.6.32). Each chart object keeps its
// uPlot and is fed new data on every poll (setData), rebuilt only when its series change.

import uPlot from "../vendor/uplot-1.6.32/uPlot.esm.js";
import { REGIMES, regimeColour, regimeKey, regimeWord } from "./format.js";

const AXIS = { stroke: "#3a3f47", grid: { stroke: "#e3e6ea", width: 1 }, ticks: { stroke: "#c9ced4", width: 1 } };
const HEIGHT_PX = 220;
// uPlot's time ticks in 24-hour UTC, the date under the first tick and each new day's: its docs' rows of [step (s),
// format, then the format at a new year, month, day, hour, minute, second, mode].
const DAY = "\n{YYYY}-{MM}-{DD}";
const UTC_TICKS = [
  [3600 * 24, "{YYYY}-{MM}-{DD}", null, null, null, null, null, null, 1],
  [3600, "{HH}:{mm}", DAY, null, DAY, null, null, null, 1],
  [60, "{HH}:{mm}", DAY, null, DAY, null, null, null, 1],
  [1, "{HH}:{mm}:{ss}", DAY, null, DAY, null, null, null, 1],
  [0.001, "{HH}:{mm}:{ss}.{fff}", DAY, null, DAY, null, null, null, 1],
];

function width(el) {
  return Math.max(320, el.clientWidth);
}

// Redraw a chart at its container's width when the window is resized.
function follow(el, chart) {
  const ro = new ResizeObserver(() => chart.plot && chart.plot.setSize({ width: width(el), height: HEIGHT_PX }));
  ro.observe(el);
}

// The regime over time: one point per classified window at the regime's row, in the regime's colour, joined by a
// grey step line so that changes read at a glance. `rows`: [{time (ISO), regime}], oldest first.
export function timeline(el) {
  const chart = { plot: null };
  follow(el, chart);
  chart.update = (rows) => {
    const xs = rows.map((r) => new Date(r.time).getTime() / 1000);
    const level = rows.map((r) => Math.max(0, REGIMES.indexOf(regimeKey(r.regime))));
    const data = [xs, level, ...REGIMES.map((g, k) => rows.map((r, i) => (regimeKey(r.regime) === g ? level[i] : null)))];
    if (chart.plot) return chart.plot.setData(data);
    const opts = {
      width: width(el), height: HEIGHT_PX, legend: { show: false }, cursor: { drag: { x: true, y: false } },
      scales: { x: { time: true }, y: { range: [-0.5, REGIMES.length - 0.5] } },
      tzDate: (ts) => uPlot.tzDate(new Date(ts * 1e3), "Etc/UTC"),
      axes: [
        { ...AXIS, label: "time (UTC)", labelSize: 22, values: UTC_TICKS, space: 90 },
        { ...AXIS, size: 110, splits: () => REGIMES.map((_, k) => k), values: (u, ticks) => ticks.map((k) => regimeWord(REGIMES[k])) },
      ],
      series: [
        {},
        { label: "regime", stroke: "#9aa1aa", width: 1.5, paths: uPlot.paths.stepped({ align: 1 }), points: { show: false } },
        ...REGIMES.map((g) => ({
          label: regimeWord(g), stroke: regimeColour(g), fill: regimeColour(g), paths: () => null,
          points: { show: true, size: 9, width: 1, stroke: "#ffffff", fill: regimeColour(g) },
        })),
      ],
    };
    chart.plot = new uPlot(opts, data, el);
  };
  return chart;
}

// The latest window's spectrum (level in dB re the fundamental over frequency in Hz) with its decisive lines:
// the fundamental and the line the reported period rests on drawn solid and labelled, the other measured lines
// dashed (labelled where there is room), the noise floor as a dotted level. Opens on the band the lines span.
// `stamp`: the window's time (a new one redraws); `marks`: [{name, freq_hz, key}], by frequency.
export function spectrum(el) {
  const chart = { plot: null, marks: [], floorDb: null };
  follow(el, chart);
  const mark = (u) => {
    const { ctx, bbox } = u;
    const px = devicePixelRatio;
    ctx.save();
    ctx.font = `${11 * px}px system-ui, sans-serif`;
    ctx.textAlign = "center";
    const taken = [];
    const free = (a, b) => taken.every(([l, r]) => b < l - 4 * px || a > r + 4 * px);
    // the key lines' labels first, then the others' where they do not collide
    for (const line of [...chart.marks.filter((m) => m.key), ...chart.marks.filter((m) => !m.key)]) {
      const x = u.valToPos(line.freq_hz, "x", true);
      if (x < bbox.left || x > bbox.left + bbox.width) continue;
      ctx.strokeStyle = line.key ? "#5b2a78" : "#9b72b8";
      ctx.lineWidth = (line.key ? 1.5 : 1) * px;
      ctx.setLineDash(line.key ? [] : [4 * px, 3 * px]);
      ctx.beginPath();
      ctx.moveTo(x, bbox.top + 16 * px);
      ctx.lineTo(x, bbox.top + bbox.height);
      ctx.stroke();
      const w = ctx.measureText(line.name).width;
      if (free(x - w / 2, x + w / 2)) {
        ctx.fillStyle = "#4a2163";
        ctx.fillText(line.name, x, bbox.top + 11 * px);
        taken.push([x - w / 2, x + w / 2]);
      }
    }
    if (chart.floorDb !== null) {
      const y = u.valToPos(chart.floorDb, "y", true);
      if (y > bbox.top && y < bbox.top + bbox.height) {
        ctx.strokeStyle = "#6b7280";
        ctx.lineWidth = px;
        ctx.setLineDash([2 * px, 3 * px]);
        ctx.beginPath();
        ctx.moveTo(bbox.left, y);
        ctx.lineTo(bbox.left + bbox.width, y);
        ctx.stroke();
        ctx.textAlign = "right";
        const label = "noise floor";
        const w = ctx.measureText(label).width;
        const x = bbox.left + bbox.width - 4 * px;
        ctx.fillStyle = "rgba(255, 255, 255, 0.85)";
        ctx.fillRect(x - w - 3 * px, y - 17 * px, w + 6 * px, 14 * px);
        ctx.fillStyle = "#4b5563";
        ctx.fillText(label, x, y - 6 * px);
      }
    }
    ctx.restore();
  };
  const band = (marks, freqHz) => {
    const top = marks.length ? Math.min(freqHz[freqHz.length - 1], 1.15 * marks[marks.length - 1].freq_hz) : null;
    return top ? [0, top] : null;
  };
  chart.update = (stamp, freqHz, levelDb, marks, floorDb) => {
    if (chart.plot && stamp === chart.stamp) return; // the same window's spectrum: keep the reader's zoom
    chart.stamp = stamp;
    chart.marks = marks;
    chart.floorDb = floorDb;
    const data = [freqHz, levelDb];
    if (chart.plot) {
      chart.plot.setData(data, false);
      const b = band(marks, freqHz);
      if (b) chart.plot.setScale("x", { min: b[0], max: b[1] });
      else chart.plot.redraw();
      return;
    }
    const opts = {
      width: width(el), height: HEIGHT_PX, legend: { show: false },
      scales: { x: { time: false } },
      axes: [
        { ...AXIS, label: "frequency (Hz)", labelSize: 22 },
        { ...AXIS, label: "level (dB re f_s)", labelSize: 22, size: 56 },
      ],
      series: [{ label: "Hz" }, { label: "dB", stroke: "#1f2933", width: 1 }],
      hooks: { draw: [mark], ready: [(u) => { const b = band(chart.marks, freqHz); if (b) u.setScale("x", { min: b[0], max: b[1] }); }] },
    };
    chart.plot = new uPlot(opts, data, el);
  };
  return chart;
}
