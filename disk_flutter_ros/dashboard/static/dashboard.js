// Operator dashboard of disk_flutter_ros: plain JS, no library, no network but this origin.
// Safety rule: data from the WebSocket is only ever shown through textContent (or drawn on
// a canvas); this file never parses data as markup.
"use strict";

(function () {
  const COLOURS = { ok: "#15803d", warn: "#f59e0b", error: "#dc2626", stale: "#6b7280", fault: "#7c3aed" };
  const WAVE_COLOURS = { FW: "#2563eb", BW: "#16a34a", RW: "#9333ea", ST: "#9ca3af" };
  const HISTORY_WINDOW_S = 600;

  const S = {
    map: null,
    namespaces: [],
    views: {},
    selected: null,
    lastMsg: 0,
    conn: "connecting",
    staleAfter: 2,
    ws: null,
    retryMs: 500,
  };

  const $ = (id) => document.getElementById(id);

  function el(tag, cls, text) {
    const e = document.createElement(tag);
    if (cls) e.className = cls;
    if (text !== undefined) e.textContent = text;
    return e;
  }

  function setText(id, text) {
    const e = $(id);
    const t = text === undefined || text === null ? "" : String(text);
    if (e.textContent !== t) e.textContent = t;
  }

  function clear(e) {
    while (e.firstChild) e.removeChild(e.firstChild);
  }

  // -- connection ----------------------------------------------------------------------
  function setConn(state) {
    S.conn = state;
    const c = $("conn");
    c.dataset.conn = state;
    c.textContent = state === "live" ? "live" : state === "lost" ? "connection lost: retrying…" : "connecting…";
  }

  function connectionOk() {
    return S.conn === "live" && performance.now() - S.lastMsg <= (S.staleAfter + 1) * 1000;
  }

  function connect() {
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    let ws;
    try {
      ws = new WebSocket(proto + "//" + location.host + "/ws");
    } catch (err) {
      setTimeout(connect, S.retryMs);
      return;
    }
    S.ws = ws;
    ws.onopen = () => {
      S.retryMs = 500;
      S.lastMsg = performance.now();
      setConn("live");
    };
    ws.onmessage = (ev) => {
      let m;
      try {
        m = JSON.parse(ev.data);
      } catch (err) {
        return;
      }
      S.lastMsg = performance.now();
      if (S.conn !== "live") setConn("live");
      if (m && m.type === "hello") onHello(m);
      else if (m && m.type === "update") onUpdate(m);
    };
    ws.onclose = () => {
      if (S.ws === ws) S.ws = null;
      setConn("lost");
      render();
      setTimeout(connect, S.retryMs);
      S.retryMs = Math.min(S.retryMs * 2, 5000);
    };
    ws.onerror = () => ws.close();
  }

  function onHello(m) {
    S.map = m.map || null;
    S.namespaces = Array.isArray(m.namespaces) ? m.namespaces.map(String) : [];
    if (typeof m.stale_after_s === "number") S.staleAfter = m.stale_after_s;
    const wanted = decodeURIComponent(location.hash.slice(1));
    if (S.namespaces.includes(wanted)) S.selected = wanted;
    if (!S.namespaces.includes(S.selected)) S.selected = S.namespaces[0] || null;
    setText("disk-name", S.map && S.map.disk ? "· " + S.map.disk : "");
    buildTabs();
    render();
  }

  function onUpdate(m) {
    if (!Array.isArray(m.saws)) return;
    for (const v of m.saws) {
      if (v && typeof v.namespace === "string") S.views[v.namespace] = v;
    }
    render();
  }

  // -- saw selection -------------------------------------------------------------------
  function buildTabs() {
    const nav = $("saws");
    clear(nav);
    for (const ns of S.namespaces) {
      const b = el("button", "saw-tab");
      b.type = "button";
      b.dataset.ns = ns;
      b.dataset.state = "stale";
      b.appendChild(el("span", "dot stale"));
      b.appendChild(el("span", "saw-name", ns));
      b.addEventListener("click", () => select(ns));
      nav.appendChild(b);
    }
  }

  function select(ns) {
    S.selected = ns;
    history.replaceState(null, "", "#" + encodeURIComponent(ns));
    render();
  }

  window.addEventListener("hashchange", () => {
    const ns = decodeURIComponent(location.hash.slice(1));
    if (S.namespaces.includes(ns)) select(ns);
  });

  // -- rendering -----------------------------------------------------------------------
  function shown(v) {
    // What the indicator shows: the view, or grey when the dashboard itself lost contact.
    if (!connectionOk()) {
      const st = S.conn === "connecting" ? "CONNECTING" : "NO CONNECTION";
      return {
        indicator: "stale",
        label: "STALE",
        state: st,
        state_line: st,
        headline: "Dashboard connection lost: reconnecting…",
        fresh: false,
      };
    }
    if (!v) {
      return { indicator: "stale", label: "STALE", state: "NO DATA", state_line: "NO DATA", headline: "Waiting for data", fresh: false };
    }
    return v;
  }

  function render() {
    for (const b of $("saws").children) {
      const s = shown(S.views[b.dataset.ns]);
      b.dataset.state = s.indicator;
      b.firstChild.className = "dot " + s.indicator;
      b.setAttribute("aria-pressed", String(b.dataset.ns === S.selected));
      b.title = b.dataset.ns + ": " + s.label + " " + s.state;
    }
    const v = S.views[S.selected];
    const s = shown(v);
    const ind = $("indicator");
    if (ind.dataset.state !== s.indicator) {
      ind.dataset.state = s.indicator;
      ind.className = "indicator " + s.indicator;
    }
    ind.dataset.fresh = String(Boolean(s.fresh));
    ind.dataset.alarm = s.state;
    ind.dataset.label = s.label;
    setText("indicator-state", s.state_line || s.state);
    setText("indicator-saw", v ? v.saw_id + " (" + v.namespace + ")" : S.selected || "");
    setText("headline", s.headline);
    document.title = s.headline + " · " + (S.selected || "") + " · Saw flutter monitor";
    const live = v && connectionOk();
    setText("advice", live ? v.advice : "");
    $("advice").dataset.stop = String(Boolean(live && v.stop));
    setText("crossing", live && v.crossing ? "On the way: " + v.crossing.replace(/^on the way: /, "") : "");
    setText("advice-reason", live ? v.advice_reason || "" : "");
    renderSpeed(v);
    setText("recommended", live ? v.recommended_text : "—");
    $("recommend-box").dataset.stale = String(Boolean(!live || v.advice_stale));
    setText("window", live ? v.window_text : "—");
    renderReason(v);
    renderDetails(v);
    renderDiagnostic(v);
    setText("calibration", v && v.calibration ? v.calibration.text + (v.calibration.state === "calibrated" ? " (calibrated zones: violet; nominal: red)" : "") : "");
    renderTransitions(v);
    drawCampbell(v, s);
    drawHistory(v);
  }

  function renderSpeed(v) {
    const dd = $("speed");
    const stale = Boolean(v && (v.speed_stale || !connectionOk()));
    const txt = v ? v.speed_text : "—";
    const age = v && v.speed_stale ? v.speed_age_text || "old" : (!connectionOk() && v ? "not live" : "");
    const key = txt + "|" + age;
    dd.dataset.stale = String(stale);
    if (dd.dataset.key === key) return;
    dd.dataset.key = key;
    clear(dd);
    dd.appendChild(document.createTextNode(txt));
    if (age) dd.appendChild(el("span", "age", age));
  }

  let lastReason = null;
  function renderReason(v) {
    const lines = v && Array.isArray(v.reason) ? v.reason.map(String) : [];
    const key = JSON.stringify(lines);
    if (key === lastReason) return;
    lastReason = key;
    const box = $("reason");
    clear(box);
    for (const line of lines) box.appendChild(el("p", "", line));
  }

  let lastDetails = null;
  function renderDetails(v) {
    const rows = v && Array.isArray(v.details) ? v.details : [];
    const key = JSON.stringify([rows, v && v.details_stale, v && v.details_age_text]);
    if (key === lastDetails) return;
    lastDetails = key;
    $("details").dataset.stale = String(Boolean(v && v.details_stale));
    setText("details-age", v && v.details_stale ? "(" + v.details_age_text + ": not live)" : "");
    const body = $("details-body");
    clear(body);
    for (const row of rows) {
      const tr = el("tr");
      tr.appendChild(el("td", "", String(row[0])));
      tr.appendChild(el("td", "", String(row[1])));
      body.appendChild(tr);
    }
  }

  function renderDiagnostic(v) {
    const d = v && v.diagnostic;
    const extra = d && d.message ? ": " + d.message : "";
    const map = v && v.map_id ? " · map " + v.map_id : "";
    setText("diagnostic", d ? "/diagnostics " + d.name + ": " + (d.label || d.indicator) + extra + " (" + d.age_s.toFixed(1) + " s ago)" + map : "");
  }

  let lastTransitions = null;
  function renderTransitions(v) {
    const hist = v && Array.isArray(v.history) ? v.history.slice(-6).reverse() : [];
    const now = Date.now();
    const items = hist.map((h) => [h.cls, new Date(now - h.start_ago_s * 1000).toLocaleTimeString() + "  " + h.state]);
    const key = JSON.stringify(items.map((i) => i[1].slice(-30)));
    if (key === lastTransitions) return;
    lastTransitions = key;
    const ol = $("transitions");
    clear(ol);
    for (const [cls, label] of items) ol.appendChild(el("li", cls, label));
  }

  // -- canvas helpers ------------------------------------------------------------------
  function setup(canvas) {
    const dpr = window.devicePixelRatio || 1;
    const w = canvas.clientWidth;
    const h = canvas.clientHeight;
    if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
      canvas.width = Math.round(w * dpr);
      canvas.height = Math.round(h * dpr);
    }
    const ctx = canvas.getContext("2d");
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, w, h);
    return { ctx, w, h };
  }

  function niceStep(span, n) {
    const raw = span / Math.max(n, 1);
    const k = Math.pow(10, Math.floor(Math.log10(raw)));
    for (const m of [1, 2, 2.5, 5, 10]) if (m * k >= raw) return m * k;
    return 10 * k;
  }

  function niceCeil(x) {
    // Same steps as viewmodel.nice_ceiling.
    if (!(x > 0)) return 1;
    const k = Math.pow(10, Math.floor(Math.log10(x)));
    for (const m of [1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10]) if (m * k >= x * 0.999999) return m * k;
    return 10 * k;
  }

  function freqMax(v) {
    const m = S.map;
    const mode = $("yrange").value;
    if (mode === "full") return m.freq_max_hz;
    let top = m.default_freq_max_hz * (mode === "double" ? 2 : 1);
    if (v && v.peaks) {
      let hi = 0;
      if (v.peaks.dominant) hi = Math.max(hi, v.peaks.dominant[1]);
      for (const p of v.peaks.spectrum || []) hi = Math.max(hi, p[1]);
      if (hi * 1.15 > top) top = niceCeil(hi * 1.15);
    }
    return Math.min(top, m.freq_max_hz);
  }

  // -- Campbell diagram ----------------------------------------------------------------
  function drawCampbell(v, s) {
    const { ctx, w, h } = setup($("campbell"));
    const m = S.map;
    if (!m) {
      ctx.fillStyle = "#6b7280";
      ctx.font = "14px sans-serif";
      ctx.fillText("waiting for the flutter map…", 20, 30);
      return;
    }
    const L = 58, R = 14, T = 14, B = 42;
    const pw = w - L - R, ph = h - T - B;
    const xmax = m.max_rpm, ymax = freqMax(v);
    const X = (r) => L + (r / xmax) * pw;
    const Y = (f) => T + ph - (f / ymax) * ph;

    // grid and ticks
    ctx.font = "12px sans-serif";
    ctx.strokeStyle = "#e5e7eb";
    ctx.fillStyle = "#374151";
    ctx.lineWidth = 1;
    const xs = niceStep(xmax, 8), ys = niceStep(ymax, 6);
    ctx.textAlign = "center";
    ctx.textBaseline = "top";
    for (let r = 0; r <= xmax + 1e-9; r += xs) {
      ctx.beginPath(); ctx.moveTo(X(r), T); ctx.lineTo(X(r), T + ph); ctx.stroke();
      ctx.fillText(String(Math.round(r)), X(r), T + ph + 4);
    }
    ctx.textAlign = "right";
    ctx.textBaseline = "middle";
    for (let f = 0; f <= ymax + 1e-9; f += ys) {
      ctx.beginPath(); ctx.moveTo(L, Y(f)); ctx.lineTo(L + pw, Y(f)); ctx.stroke();
      ctx.fillText(String(+f.toFixed(2)), L - 5, Y(f));
    }
    ctx.textAlign = "center";
    ctx.textBaseline = "bottom";
    ctx.fillText("Speed (rpm)", L + pw / 2, h - 2);
    ctx.save();
    ctx.translate(13, T + ph / 2);
    ctx.rotate(-Math.PI / 2);
    ctx.textBaseline = "middle";
    ctx.fillText("Frequency (Hz), space-fixed", 0, 0);
    ctx.restore();

    ctx.save();
    ctx.beginPath();
    ctx.rect(L, T, pw, ph);
    ctx.clip();

    // zones
    for (const z of m.zones) {
      if (z.start_rpm === null || z.end_rpm === null) continue;
      ctx.fillStyle = z.kind === "flutter" ? "rgba(220,38,38,0.16)" : "rgba(234,88,12,0.16)";
      const x0 = X(z.start_rpm), x1 = X(z.end_rpm);
      ctx.fillRect(x0, T, Math.max(x1 - x0, 2), ph);
      if (z.frequency_hz !== null) {
        ctx.strokeStyle = z.kind === "flutter" ? "#dc2626" : "#ea580c";
        ctx.lineWidth = 3;
        ctx.beginPath(); ctx.moveTo(x0, Y(z.frequency_hz)); ctx.lineTo(Math.max(x1, x0 + 2), Y(z.frequency_hz)); ctx.stroke();
      }
    }
    // live calibration: the calibrated flutter zones (violet, hatched edges)
    if (v && v.calibration && v.calibration.zones_rpm.length && v.calibration.state === "calibrated") {
      ctx.fillStyle = "rgba(123,63,191,0.18)";
      ctx.strokeStyle = "#7b3fbf";
      ctx.lineWidth = 1.5;
      ctx.setLineDash([2, 2]);
      for (const z of v.calibration.zones_rpm) {
        const x0 = X(z[0]), x1 = X(z[1]);
        ctx.fillRect(x0, T, Math.max(x1 - x0, 2), ph);
        ctx.beginPath(); ctx.moveTo(x0, T); ctx.lineTo(x0, T + ph); ctx.moveTo(x1, T); ctx.lineTo(x1, T + ph); ctx.stroke();
      }
      ctx.setLineDash([]);
    }
    // the saw's current zone, outlined
    if (v && v.zone) {
      ctx.strokeStyle = "#991b1b";
      ctx.lineWidth = 1.5;
      ctx.setLineDash([4, 3]);
      ctx.strokeRect(X(v.zone.start_rpm), T + 1, X(v.zone.end_rpm) - X(v.zone.start_rpm), ph - 2);
      ctx.setLineDash([]);
    }
    // critical speeds
    ctx.strokeStyle = "#6b7280";
    ctx.fillStyle = "#4b5563";
    ctx.lineWidth = 1;
    ctx.setLineDash([5, 4]);
    ctx.font = "11px sans-serif";
    ctx.textAlign = "left";
    ctx.textBaseline = "top";
    let lastLabelX = -1e9;
    for (const c of m.critical.slice().sort((a, b) => a.rpm - b.rpm)) {
      if (c.rpm === null) continue;
      ctx.beginPath(); ctx.moveTo(X(c.rpm), T); ctx.lineTo(X(c.rpm), T + ph); ctx.stroke();
      if (X(c.rpm) - lastLabelX > 34) {  // the cos/sin pair of a mode sits close: one label
        ctx.fillText(c.label, X(c.rpm) + 2, T + 2);
        lastLabelX = X(c.rpm);
      }
    }
    ctx.setLineDash([]);

    // branches, coloured per point by wave type
    ctx.lineWidth = 1.6;
    for (const b of m.branches) {
      let prev = null;
      for (let i = 0; i < b.rpm.length; i++) {
        const r = b.rpm[i], f = b.freq[i];
        if (r === null || f === null) { prev = null; continue; }
        const p = [X(r), Y(f)];
        if (prev) {
          ctx.strokeStyle = WAVE_COLOURS[b.wave[i]] || "#9ca3af";
          ctx.beginPath(); ctx.moveTo(prev[0], prev[1]); ctx.lineTo(p[0], p[1]); ctx.stroke();
        }
        prev = p;
      }
    }
    // branch labels at the right end, when the end is in range
    ctx.font = "10px sans-serif";
    ctx.textAlign = "right";
    ctx.textBaseline = "bottom";
    const ends = [];
    for (const b of m.branches) {
      const n = b.freq.length - 1;
      const f = b.freq[n];
      if (f === null || f > ymax * 0.98 || f < ymax * 0.03) continue;
      ends.push([Y(f), b.label, WAVE_COLOURS[b.wave[n]] || "#6b7280"]);
    }
    ends.sort((a, b) => a[0] - b[0]);
    let lastY = -1e9;
    for (const [y, label, col] of ends) {
      if (y - lastY < 11) continue;  // no overlapping labels
      ctx.fillStyle = col;
      ctx.fillText(label, L + pw - 2, y - 1);
      lastY = y;
    }

    if (v && v.peaks) {
      // recommended speed
      if (connectionOk() && v.live && !v.map_mismatch && v.recommended_rpm !== null && v.speed_rpm !== null && Math.abs(v.recommended_rpm - v.speed_rpm) > 0.5) {
        ctx.strokeStyle = "#15803d";
        ctx.lineWidth = 2.5;
        ctx.setLineDash([8, 5]);
        ctx.beginPath(); ctx.moveTo(X(v.recommended_rpm), T); ctx.lineTo(X(v.recommended_rpm), T + ph); ctx.stroke();
        ctx.setLineDash([]);
      }
      // trail of measured dominant peaks (older = fainter)
      for (const p of v.peaks.trail) {
        const a = Math.max(0.08, 1 - p[2] / 60);
        ctx.fillStyle = "rgba(17,24,39," + (0.5 * a).toFixed(3) + ")";
        ctx.beginPath(); ctx.arc(X(p[0]), Y(p[1]), 2.2, 0, 2 * Math.PI); ctx.fill();
      }
      // spectrum peaks
      ctx.strokeStyle = "#0891b2";
      ctx.lineWidth = 2;
      for (const p of v.peaks.spectrum) {
        const r = 3 + 5 * Math.max(0, Math.min(1, p[2]));
        const x = X(p[0]), y = Y(p[1]);
        ctx.beginPath(); ctx.moveTo(x, y - r); ctx.lineTo(x + r, y); ctx.lineTo(x, y + r); ctx.lineTo(x - r, y); ctx.closePath(); ctx.stroke();
      }
    }
    // operating point: the current speed as a vertical line, the dominant peak on it;
    // an old speed (no live data) only as a thin grey dashed line, labelled with its age
    if (v && v.speed_rpm !== null && v.map_mismatch) {
      // another disk's diagram: no operating point on it
    } else if (v && v.speed_rpm !== null && (v.speed_stale || !connectionOk())) {
      ctx.strokeStyle = "#9ca3af";
      ctx.lineWidth = 1.5;
      ctx.setLineDash([3, 4]);
      ctx.beginPath(); ctx.moveTo(X(v.speed_rpm), T); ctx.lineTo(X(v.speed_rpm), T + ph); ctx.stroke();
      ctx.setLineDash([]);
      ctx.fillStyle = "#6b7280";
      ctx.font = "11px sans-serif";
      ctx.textAlign = "left";
      ctx.textBaseline = "top";
      ctx.fillText("last speed, " + (v.speed_age_text || "not live"), X(v.speed_rpm) + 4, T + 30);
    } else if (v && v.speed_rpm !== null) {
      const col = COLOURS[s.indicator] || COLOURS.stale;
      ctx.strokeStyle = col;
      ctx.lineWidth = 2.5;
      ctx.beginPath(); ctx.moveTo(X(v.speed_rpm), T); ctx.lineTo(X(v.speed_rpm), T + ph); ctx.stroke();
      const d = v.peaks && v.peaks.dominant;
      if (d && connectionOk()) {
        ctx.fillStyle = col;
        ctx.strokeStyle = "#111827";
        ctx.lineWidth = 2;
        ctx.beginPath(); ctx.arc(X(d[0]), Y(d[1]), 7, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
      }
    }
    if (v && v.map_mismatch) {
      ctx.fillStyle = "rgba(124,58,237,0.85)";
      ctx.fillRect(L + 10, T + 10, pw - 20, 46);
      ctx.fillStyle = "#ffffff";
      ctx.font = "bold 15px sans-serif";
      ctx.textAlign = "center";
      ctx.textBaseline = "middle";
      ctx.fillText("MAP MISMATCH: this diagram is of another disk than the monitor's (" + v.map_id + ")", L + pw / 2, T + 33);
    }
    ctx.restore();
    // speed marker under the axis
    if (v && v.speed_rpm !== null && v.live && !v.map_mismatch && connectionOk()) {
      const x = Math.min(Math.max(X(v.speed_rpm), L), L + pw);
      ctx.fillStyle = COLOURS[s.indicator] || COLOURS.stale;
      ctx.beginPath(); ctx.moveTo(x, T + ph); ctx.lineTo(x - 6, T + ph + 10); ctx.lineTo(x + 6, T + ph + 10); ctx.closePath(); ctx.fill();
    }
    ctx.strokeStyle = "#9ca3af";
    ctx.lineWidth = 1;
    ctx.strokeRect(L, T, pw, ph);
  }

  // -- history strip -------------------------------------------------------------------
  function historySpan(hist) {
    // 1 min at first, growing with the history up to 10 min.
    let oldest = 0;
    for (const seg of hist) oldest = Math.max(oldest, seg.start_ago_s);
    const steps = [60, 120, 300, 600];
    for (const s of steps) if (oldest <= s) return s;
    return HISTORY_WINDOW_S;
  }

  function drawHistory(v) {
    const { ctx, w, h } = setup($("history"));
    const hist = (v && Array.isArray(v.history)) ? v.history : [];
    const span = historySpan(hist);
    setText("history-span", "(last " + span / 60 + " min)");
    const L = 4, R = 4, top = 3, barH = h - 20;
    const pw = w - L - R;
    const X = (ago) => L + pw - (Math.min(ago, span) / span) * pw;
    ctx.fillStyle = "#f9fafb";
    ctx.fillRect(L, top, pw, barH);
    for (const seg of hist) {
      const x0 = X(seg.start_ago_s), x1 = X(seg.end_ago_s);
      ctx.fillStyle = COLOURS[seg.cls] || COLOURS.stale;
      ctx.fillRect(x0, top, Math.max(x1 - x0, 1.5), barH);
    }
    ctx.fillStyle = "#4b5563";
    ctx.font = "11px sans-serif";
    ctx.textBaseline = "top";
    for (const frac of [1, 0.75, 0.5, 0.25, 0]) {
      const ago = span * frac;
      const label = ago === 0 ? "now" : ago >= 60 ? "−" + +(ago / 60).toFixed(2) + " min" : "−" + ago + " s";
      ctx.textAlign = frac === 1 ? "left" : frac === 0 ? "right" : "center";
      ctx.fillText(label, X(ago), top + barH + 3);
    }
  }

  $("yrange").addEventListener("change", render);
  window.addEventListener("resize", render);
  setInterval(() => {
    if (S.conn === "live" && !connectionOk()) setConn("lost");
    // A socket that stays open but silent is dead: drop it, onclose reconnects.
    if (S.ws && S.ws.readyState === WebSocket.OPEN && performance.now() - S.lastMsg > 5000) S.ws.close();
    render();
  }, 500);
  setConn("connecting");
  render();
  connect();
})();
