// The live stream: one WebSocket that reconnects by itself with exponential backoff.
//
// States: "connecting" (first attempt), "live" (open and receiving), "reconnecting" (waiting
// for the next attempt, `retryAt` is when), "auth" (the server refused us; needs a token).
// A socket that stays silent for `silenceMs` is presumed dead and replaced.

const AUTH_CLOSE_CODES = new Set([1008, 4001, 4003, 4401, 4403]);

export class Stream {
  constructor({ url, onMessage, onState, onRefused, minDelayMs = 500, maxDelayMs = 10000, silenceMs = 30000 }) {
    this.url = url;
    this.onMessage = onMessage;
    this.onState = onState;
    this.onRefused = onRefused;
    this.minDelayMs = minDelayMs;
    this.maxDelayMs = maxDelayMs;
    this.silenceMs = silenceMs;
    this.ws = null;
    this.attempt = 0;
    this.failedBeforeOpen = 0;
    this.timer = null;
    this.watchdog = null;
    this.stopped = true;
    this.state = "connecting";
    this.retryAt = null;
    this.refused = false;
  }

  /** The server is up but refuses us (no or wrong token): say so until a socket opens. */
  markRefused() {
    this.refused = true;
    if (this.state !== "live") this._set("auth", this.retryAt);
  }

  start() {
    this.stopped = false;
    this._connect();
  }

  stop() {
    this.stopped = true;
    clearTimeout(this.timer);
    clearTimeout(this.watchdog);
    if (this.ws) {
      const ws = this.ws;
      this.ws = null;
      ws.onclose = ws.onerror = ws.onmessage = ws.onopen = null;
      ws.close();
    }
  }

  /** Drop the current socket (if any) and connect again at once (e.g. a new token). */
  restart() {
    this.stop();
    this.refused = false;
    this.attempt = 0;
    this.failedBeforeOpen = 0;
    this._set(this.state === "live" ? "reconnecting" : "connecting");
    this.start();
  }

  retryNow() {
    if (this.state === "live") return;
    clearTimeout(this.timer);
    this._connect();
  }

  _set(state, retryAt = null) {
    this.state = state;
    this.retryAt = retryAt;
    this.onState?.(state, retryAt);
  }

  _connect() {
    clearTimeout(this.timer);
    if (this.stopped) return;
    let ws;
    try {
      ws = new WebSocket(this.url());
    } catch {
      this._scheduleRetry();
      return;
    }
    this.ws = ws;
    let opened = false;
    ws.onopen = () => {
      opened = true;
      this.failedBeforeOpen = 0;
      this._feedWatchdog();
    };
    ws.onmessage = (ev) => {
      this._feedWatchdog();
      if (this.state !== "live") {
        this.attempt = 0;
        this.refused = false;
        this._set("live");
      }
      let msg;
      try {
        msg = JSON.parse(ev.data);
      } catch {
        return;
      }
      if (msg && typeof msg === "object") this.onMessage?.(msg);
    };
    ws.onerror = () => {
      /* onclose follows and decides */
    };
    ws.onclose = (ev) => {
      if (this.ws !== ws) return;
      this.ws = null;
      clearTimeout(this.watchdog);
      if (this.stopped) return;
      if (AUTH_CLOSE_CODES.has(ev.code)) {
        this.refused = true;
        this.onRefused?.("closed", ev.code);
        this._scheduleRetry(this.maxDelayMs);
        return;
      }
      if (!opened) {
        this.failedBeforeOpen += 1;
        // A handshake refused by a reachable server (401) looks like this to a browser.
        if (this.failedBeforeOpen === 2) this.onRefused?.("handshake", ev.code);
      }
      this._scheduleRetry();
    };
  }

  _feedWatchdog() {
    clearTimeout(this.watchdog);
    this.watchdog = setTimeout(() => {
      if (this.ws) this.ws.close(4000, "silent");
    }, this.silenceMs);
  }

  _scheduleRetry(delayMs = null) {
    const state = "reconnecting";
    if (this.stopped) return;
    const base = Math.min(this.maxDelayMs, this.minDelayMs * 2 ** this.attempt);
    const delay = delayMs ?? base * (0.8 + 0.4 * Math.random());
    this.attempt += 1;
    const at = Date.now() + delay;
    this._set(this.refused ? "auth" : state, at);
    this.timer = setTimeout(() => this._connect(), delay);
  }
}
