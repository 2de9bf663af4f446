// The service's public API as the page reads it: every call answers {ok, status, data} or {ok: false, missing}
// (the route is not on this service: 404/405) or {ok: false, error} (unreachable, timed out, 5xx), so a view can
// say which, and a service without the store's routes is shown as such rather than as broken.

const TIMEOUT_MS = 4000;

export async function get(path) {
  const ctl = new AbortController();
  const timer = setTimeout(() => ctl.abort(), TIMEOUT_MS);
  try {
    const r = await fetch(path, { signal: ctl.signal, headers: { Accept: "application/json" } });
    const data = await r.json().catch(() => null);
    if (r.ok) return { ok: true, status: r.status, data };
    if (r.status === 404 || r.status === 405) return { ok: false, status: r.status, missing: true, data };
    return { ok: false, status: r.status, error: reason(data) || `HTTP ${r.status}`, data };
  } catch (e) {
    return { ok: false, status: 0, error: e.name === "AbortError" ? "timed out" : "unreachable" };
  } finally {
    clearTimeout(timer);
  }
}

// The reason a 4xx/5xx gives: native routes {"detail": [...] | "..."}, the OIP routes {"error": "..."}.
export function reason(body) {
  if (!body) return "";
  if (typeof body.error === "string") return body.error;
  if (typeof body.detail === "string") return body.detail;
  if (Array.isArray(body.detail)) return body.detail.map((d) => d.msg).join("; ");
  return "";
}

// A list answer: a bare array, or the array under the first of `keys` the object has.
export function items(data, ...keys) {
  if (Array.isArray(data)) return data;
  for (const k of keys) if (data && Array.isArray(data[k])) return data[k];
  return [];
}
