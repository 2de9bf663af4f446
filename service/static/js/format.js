// Words, numbers and times as the page writes them; colours from /dashboard/regimes.css (the figures' palette).

export const REGIMES = ["periodic", "quasi_periodic", "chaotic", "unknown"];

// The classifier's word for a regime ("quasi-periodic" and "quasi_periodic" are one regime).
export function regimeKey(word) {
  return String(word || "unknown").replace("-", "_");
}

export function regimeWord(word) {
  return regimeKey(word).replace("_", "-");
}

export function regimeColour(word) {
  const css = getComputedStyle(document.documentElement);
  return css.getPropertyValue(`--regime-${regimeKey(word)}`).trim() || css.getPropertyValue("--regime-unknown").trim();
}

// A regime chip: a swatch in the regime's colour beside the word (the word carries the meaning; the colour helps).
export function chip(word, extra) {
  const span = document.createElement("span");
  span.className = "chip";
  span.dataset.regime = regimeKey(word);
  const dot = document.createElement("span");
  dot.className = "swatch";
  dot.style.background = regimeColour(word);
  dot.setAttribute("aria-hidden", "true");
  span.append(dot, regimeWord(word));
  if (extra) {
    const small = document.createElement("span");
    small.className = "chip-extra";
    small.textContent = extra;
    span.append(small);
  }
  return span;
}

export function time(iso) {
  if (!iso) return "—";
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? String(iso) : d.toISOString().replace("T", " ").slice(0, 19) + " UTC";
}

export function ago(iso, now = Date.now()) {
  const d = new Date(iso);
  if (!iso || Number.isNaN(d.getTime())) return "";
  const s = Math.max(0, Math.round((now - d.getTime()) / 1000));
  if (s < 90) return `${s} s ago`;
  if (s < 5400) return `${Math.round(s / 60)} min ago`;
  if (s < 129600) return `${Math.round(s / 3600)} h ago`;
  return `${Math.round(s / 86400)} d ago`;
}

export function num(x, digits = 3) {
  return typeof x === "number" && Number.isFinite(x) ? Number(x.toPrecision(digits)).toString() : "—";
}

// A definition list from [term, value] pairs; a value is text or a node; empty values are left out.
export function facts(dl, pairs) {
  dl.replaceChildren();
  for (const [term, value] of pairs) {
    if (value === undefined || value === null || value === "") continue;
    const dt = document.createElement("dt");
    dt.textContent = term;
    const dd = document.createElement("dd");
    dd.append(value instanceof Node ? value : String(value));
    dl.append(dt, dd);
  }
}

export function note(el, text) {
  el.hidden = !text;
  el.textContent = text || "";
}
