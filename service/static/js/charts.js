// The two charts, drawn with uPlot (vendored: /dashboard/vendor/uplot-1.6.32). Each chart object keeps its
// uPlot and is fed new data on every poll (setData), rebuilt only when its series change.

import uPlot from "../vendor/uplot-1.6.32/uPlot.esm.js";
import { REGIMES, regimeColour, regimeKey, regimeWord } from "./format.js";

const AXIS = { stroke: "#3a3f47", grid: { stroke: "#e3e6ea", width: 1 }, ticks: { stroke: "#c9ced4", width: 1 } };
const HEIGHT_PX = 220;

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
      axes: [
        { ...AXIS },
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

// The latest window's spectrum (level in dB over frequency in Hz) with its decisive lines drawn as dashed
// markers and labelled. `lines`: [{name, freq_hz, level_db}].
export function spectrum(el) {
  const chart = { plot: null, lines: [] };
  follow(el, chart);
  const mark = (u) => {
    const { ctx, bbox } = u;
    ctx.save();
    ctx.font = `${11 * devicePixelRatio}px system-ui, sans-serif`;
    ctx.textAlign = "center";
    for (const line of chart.lines) {
      const x = u.valToPos(line.freq_hz, "x", true);
      if (x < bbox.left || x > bbox.left + bbox.width) continue;
      ctx.strokeStyle = "#7a3e9d";
      ctx.lineWidth = devicePixelRatio;
      ctx.setLineDash([4 * devicePixelRatio, 3 * devicePixelRatio]);
      ctx.beginPath();
      ctx.moveTo(x, bbox.top + 14 * devicePixelRatio);
      ctx.lineTo(x, bbox.top + bbox.height);
      ctx.stroke();
      ctx.fillStyle = "#5b2a78";
      ctx.fillText(line.name, x, bbox.top + 10 * devicePixelRatio);
    }
    ctx.restore();
  };
  chart.update = (freqHz, levelDb, lines) => {
    chart.lines = lines;
    const data = [freqHz, levelDb];
    if (chart.plot) {
      chart.plot.setData(data);
      return;
    }
    const opts = {
      width: width(el), height: HEIGHT_PX, legend: { show: false },
      scales: { x: { time: false } },
      axes: [
        { ...AXIS, label: "frequency (Hz)", labelSize: 22 },
        { ...AXIS, label: "level (dB)", labelSize: 22, size: 56 },
      ],
      series: [{ label: "Hz" }, { label: "dB", stroke: "#1f2933", width: 1 }],
      hooks: { draw: [mark] },
    };
    chart.plot = new uPlot(opts, data, el);
  };
  return chart;
}
