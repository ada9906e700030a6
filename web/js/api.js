// HTTP access to the ABBRA service: relative URLs (works behind a path prefix), the access
// token from localStorage sent as a Bearer header, and errors turned into readable messages.

const TOKEN_KEY = "abbra.token";

/** The server answered 401: a (valid) access token is needed. */
export class AuthRequired extends Error {
  constructor(message = "This server requires an access token") {
    super(message);
    this.name = "AuthRequired";
  }
}

/** The server answered with a 4xx/5xx other than 401; `message` says what is wrong. */
export class ApiError extends Error {
  constructor(status, message, body) {
    super(message);
    this.name = "ApiError";
    this.status = status;
    this.body = body;
  }
}

export function getToken() {
  try {
    return localStorage.getItem(TOKEN_KEY) || "";
  } catch {
    return "";
  }
}

export function setToken(token) {
  try {
    if (token) localStorage.setItem(TOKEN_KEY, token);
    else localStorage.removeItem(TOKEN_KEY);
  } catch {
    /* private mode: the token lives for this page only */
  }
}

/** Turn FastAPI / pydantic error bodies into one line that names the field. */
export function describeError(body, fallback) {
  if (body == null) return fallback;
  if (typeof body === "string") return body || fallback;
  const detail = body.detail ?? body.error ?? body.message;
  if (typeof detail === "string") return detail;
  if (Array.isArray(detail)) {
    return detail
      .map((d) => {
        const loc = Array.isArray(d.loc) ? d.loc.filter((p) => p !== "body").join(".") : "";
        return loc ? `${loc}: ${d.msg}` : String(d.msg ?? JSON.stringify(d));
      })
      .join("; ");
  }
  if (detail && typeof detail === "object") return detail.message || JSON.stringify(detail);
  return fallback;
}

/** Fetch JSON from `path` (relative, e.g. "api/v1/tasks"). Throws AuthRequired or ApiError. */
export async function api(path, { method = "GET", body, headers = {}, signal } = {}) {
  const h = { Accept: "application/json", ...headers };
  const token = getToken();
  if (token) h.Authorization = `Bearer ${token}`;
  if (body !== undefined) h["Content-Type"] = "application/json";
  let res;
  try {
    res = await fetch(path, {
      method,
      headers: h,
      body: body === undefined ? undefined : JSON.stringify(body),
      cache: "no-store",
      signal,
    });
  } catch (err) {
    throw new ApiError(0, "The server cannot be reached", null);
  }
  const text = await res.text();
  let data = null;
  if (text) {
    try {
      data = JSON.parse(text);
    } catch {
      data = text;
    }
  }
  if (res.status === 401) throw new AuthRequired(describeError(data, "Access token required"));
  if (!res.ok) throw new ApiError(res.status, describeError(data, `${res.status} ${res.statusText}`), data);
  return data;
}

/** Fetch a binary body (a map image) from `path`, with the token. Throws ApiError. */
export async function fetchBlob(path) {
  const token = getToken();
  const headers = token ? { Authorization: `Bearer ${token}` } : {};
  let res;
  try {
    res = await fetch(path, { headers });
  } catch {
    throw new ApiError(0, "The server cannot be reached", null);
  }
  if (!res.ok) throw new ApiError(res.status, `${res.status} ${res.statusText}`, null);
  return res.blob();
}

/** The WebSocket URL of the stream, relative to the page, with ?token= when one is stored. */
export function streamUrl() {
  const url = new URL("api/v1/stream", window.location.href);
  url.protocol = url.protocol === "https:" ? "wss:" : "ws:";
  const token = getToken();
  if (token) url.searchParams.set("token", token);
  return url.toString();
}
