// TTBI bridge deck monitor: the browser side. No libraries; everything is drawn on canvases
// (charts.js: buckets and drawing helpers; panels.js: the side panels and the PNG export).
//
// The node sends, 20 times a second, a JSON frame with the min/max buckets that changed since
// this page's last frame (per accelerometer, deflection station, wheel, the leading wheel's
// position and the interface force), the running statistics, the train's wheels and the markers
// (train on / off the span, each wheel over the RSSI), and, when the run's analysis is new, the
// EN 1990 verdict, spectra and exceedances, and when the inspection's fused estimate is new, that
// (kept across runs: each train is a run of its own). The page keeps the whole run and draws the time range
// in view: following the newest sample (live), or paused, zoomed and scrolled with the slider.
"use strict";

(function () {
  const C = window.TTBIcharts, P = window.TTBIpanels;
  const BENCH = /[?&]bench\b/.test(location.search);
  const S = {
    ws: null, state: "connecting", everConnected: false, hello: null, cfg: null,
    epoch: null, frame: null, frames: 0, lastFrameWall: 0, scale: "auto",
    channels: new Map(), wheelHists: [], wheelIds: "", leadHist: C.newHist(), dispHists: new Map(), ifaceHist: C.newHist(),
    analysis: null, analysisDirty: true, events: [], fused: null, fusedSeq: 0, historyKey: "", historyPlot: null, drawPending: false, drawLog: [], reconnectDelay: 500,
    view: { follow: true, all: false, width: 2.0, end: 0 }, hoverT: null, lastRange: null, sideDrawn: 0, sideKey: "",
  };
  window.ttbi = S;                                    // for tests and the benchmark

  const $ = (id) => document.getElementById(id);
  const fmt = (v, d) => (v === null || v === undefined || !isFinite(v)) ? "\u2013" : v.toFixed(d);

  // ------------------------------------------------------------------ the time range in view
  function runBounds(f) {
    const t0 = f.k_first === null || f.k_first === undefined ? 0 : f.k_first * f.dt;
    return [Math.min(0, t0), Math.max((f.k_hi + 1) * f.dt, t0 + f.dt)];
  }
  function viewRange(f) {
    const [first, head] = runBounds(f), V = S.view;
    let t0, t1;
    if (V.all) { t0 = first; t1 = Math.max(head, first + 10 * f.dt); }
    else {
      t1 = V.follow ? Math.max(head, first + V.width) : V.end;
      t0 = t1 - V.width;
    }
    const kLo = Math.floor(t0 / f.dt + 1e-9), kHi = Math.max(kLo + 1, Math.ceil(t1 / f.dt - 1e-9) - 1);
    const live = V.follow && S.hoverT === null;
    const tc = S.hoverT !== null ? S.hoverT : V.follow ? head : t1;
    return { t0, t1, kLo, kHi, tc, live, hoverT: S.hoverT };
  }
  function panelKey(v) {                              // what the side panels were last drawn for
    return (v.live ? "live" : v.t0 + ":" + v.t1) + ":" + v.hoverT;
  }
  function setView(changes) {
    Object.assign(S.view, changes);
    $("pause-btn").textContent = S.view.follow ? "Pause" : "Follow live";
    $("pause-btn").dataset.follow = S.view.follow ? "true" : "false";
    $("all-btn").classList.toggle("on", S.view.all);
    requestDraw();
  }
  function jumpTo(t) {                                // centre the view on t (the exceedance log)
    setView({ follow: false, all: false, end: t + S.view.width / 2 });
  }

  // ------------------------------------------------------------------ accelerometer cards
  function stationLabel(id) {
    const m = /^span_(\d+)_(\d+)$/.exec(id);
    return m ? m[1] + "/" + m[2] + " span" : id;
  }
  function makeCard(id) {
    const el = document.createElement("div");
    el.className = "card nodata";
    el.dataset.channel = id;
    el.innerHTML =
      '<div class="card-head"><span class="name"></span><span class="pos"></span><span class="rawtag" hidden>raw &gt; limit</span>' +
      '<span class="badge">NO DATA</span></div>' +
      '<div class="plots"><canvas class="trace"></canvas><canvas class="spectrum" title="PSD (m/s\u00b2)\u00b2/Hz of the run"></canvas></div>' +
      '<div class="stats">' +
      '<div class="stat"><label>raw peak |a|</label><span class="v" data-role="peak">\u2013</span><span class="u">m/s\u00b2</span></div>' +
      '<div class="stat peak"><label>EN 1990 peak</label><span class="v" data-role="fpeak">\u2013</span></div>' +
      '<div class="stat"><label>RMS</label><span class="v" data-role="rms">\u2013</span></div>' +
      '<div class="stat"><label>now</label><span class="v" data-role="now">\u2013</span></div>' +
      '<div class="stat"><label>of limit <span class="util-label" data-role="util">\u2013</span></label>' +
      '<div class="util"><div class="bar"></div></div></div></div>';
    el.querySelector(".name").textContent = id;
    $("channels").appendChild(el);
    return el;
  }
  function channel(id) {
    let ch = S.channels.get(id);
    if (!ch) {
      ch = { id, hist: C.newHist(), el: makeCard(id), info: null, spectrumKey: null };
      ch.canvas = ch.el.querySelector("canvas.trace");
      ch.spectrum = ch.el.querySelector("canvas.spectrum");
      for (const role of ["peak", "fpeak", "rms", "now", "util"]) ch[role + "El"] = ch.el.querySelector('[data-role="' + role + '"]');
      ch.barEl = ch.el.querySelector(".util .bar");
      attachHover(ch.canvas, 38, 6);
      S.channels.set(id, ch);
    }
    return ch;
  }

  function drawTrace(ch, f, v) {
    const { ctx, w, h } = C.fitCanvas(ch.canvas);
    const box = { left: 38, top: 6, pw: w - 44, ph: h - 22 }, limit = f.limit;
    const cols = Math.max(10, Math.floor(box.pw)), col = C.columns(ch.hist, v.kLo, v.kHi, cols);
    const R = S.scale === "limit" ? Math.max(1.2 * limit, 1.1 * col.absMax) : Math.max(1.15 * col.absMax, 0.02);
    const X = (c) => box.left + (c + 0.5) * box.pw / cols, Y = (val) => box.top + box.ph / 2 - val / R * box.ph / 2;
    ctx.clearRect(0, 0, w, h);
    ctx.fillStyle = "#0c1426"; ctx.fillRect(box.left, box.top, box.pw, box.ph);
    C.timeAxis(ctx, box, v.t0, v.t1, true);
    C.valueAxis(ctx, box, -R, R, 4, 6);
    if (limit < R) {
      ctx.save(); ctx.setLineDash([6, 4]); ctx.strokeStyle = "#f87171"; ctx.lineWidth = 1.2;
      for (const s of [1, -1]) { const y = Y(s * limit); ctx.beginPath(); ctx.moveTo(box.left, y); ctx.lineTo(box.left + box.pw, y); ctx.stroke(); }
      ctx.restore();
      ctx.fillStyle = "#f87171"; ctx.textAlign = "right"; ctx.textBaseline = "bottom"; ctx.font = "10px DejaVu Sans, sans-serif";
      ctx.fillText("limit \u00b1" + limit, box.left + box.pw - 4, Y(limit) - 1);
    }
    ctx.save(); ctx.beginPath(); ctx.rect(box.left, box.top, box.pw, box.ph); ctx.clip();
    ctx.lineWidth = 1.1; ctx.strokeStyle = "#38bdf8"; ctx.lineJoin = "round";
    C.envelopePath(ctx, col, X, Y); ctx.stroke();
    if (limit < R) {                                  // the parts beyond the limit again, in red
      ctx.beginPath(); ctx.rect(box.left, box.top, box.pw, Y(limit) - box.top); ctx.rect(box.left, Y(-limit), box.pw, box.top + box.ph - Y(-limit)); ctx.clip();
      ctx.strokeStyle = "#ef4444"; ctx.lineWidth = 1.6; C.envelopePath(ctx, col, X, Y); ctx.stroke();
    }
    ctx.restore();
    C.markers(ctx, box, v.t0, v.t1, f.events, v.hoverT, false);
    const info = ch.info;                             // the run's raw peak, if it is in view
    if (info && info.peak_t !== null && info.peak_val !== null && info.peak_t >= v.t0 && info.peak_t <= v.t1) {
      const x = box.left + (info.peak_t - v.t0) / (v.t1 - v.t0) * box.pw, y = Math.max(box.top, Math.min(box.top + box.ph, Y(info.peak_val)));
      ctx.fillStyle = info.over ? "#ef4444" : "#fbbf24";
      ctx.beginPath(); ctx.arc(x, y, 3.2, 0, 2 * Math.PI); ctx.fill();
    }
    if (!col.any) C.noData(ctx, box);
    C.frameBox(ctx, box);
  }

  function updateCard(ch, f) {
    const info = ch.info, el = ch.el, has = info && info.n > 0;
    const an = S.analysis && S.analysis.channels.find((c) => c.id === ch.id);
    const over = !!(info && info.over), verdict = an && an.passed !== null ? (an.passed ? "pass" : "fail") : "";
    el.classList.toggle("over", over);
    el.classList.toggle("fail", verdict === "fail");
    el.classList.toggle("nodata", !has);
    el.dataset.over = over ? "true" : "false";
    el.dataset.verdict = verdict;
    el.dataset.samples = has ? info.n : 0;
    el.querySelector(".rawtag").hidden = !over;
    el.querySelector(".badge").textContent = !has ? "NO DATA" : verdict === "fail" ? "EN 1990 FAIL" : verdict === "pass" ? "EN 1990 PASS" : "ANALYSING";
    el.querySelector(".pos").textContent = info && info.x !== null ? "x = " + info.x.toFixed(2) + " m \u00b7 " + stationLabel(ch.id) : "";
    ch.peakEl.textContent = has ? fmt(info.peak, 3) : "\u2013";
    ch.peakEl.dataset.value = has ? info.peak : "";
    ch.fpeakEl.textContent = an ? fmt(an.filtered_peak, 3) : "\u2013";
    ch.fpeakEl.dataset.value = an && an.filtered_peak !== null ? an.filtered_peak : "";
    ch.rmsEl.textContent = has ? fmt(info.rms, 3) : "\u2013";
    ch.nowEl.textContent = has ? fmt(info.last, 3) : "\u2013";
    const u = an && an.filtered_peak !== null ? an.filtered_peak / f.limit : 0;
    ch.utilEl.textContent = an ? Math.round(100 * u) + " %" : "";
    ch.barEl.style.width = Math.min(100, 100 * u) + "%";
    ch.barEl.className = "bar" + (u > 1 ? " bad" : u > 0.8 ? " warn" : "");
    const key = S.analysis ? S.analysis.run_samples + ":" + ch.spectrum.clientWidth : "none";
    if (key !== ch.spectrumKey) {                     // spectra change with the analysis only
      ch.spectrumKey = key;
      C.drawSpectrum(ch.spectrum, an && an.spectrum, S.analysis || {});
      ch.spectrum.dataset.points = an && an.spectrum ? an.spectrum.f.length : 0;
    }
  }

  // ------------------------------------------------------------------ status
  function computeState() {
    const f = S.frame, now = Date.now();
    if (!S.ws || S.ws.readyState !== WebSocket.OPEN) return S.everConnected ? "disconnected" : "connecting";
    if (!f) return "connecting";
    if (now - S.lastFrameWall > 3000) return "disconnected";
    if (f.data_age_s === null) return "nodata";
    if (f.data_age_s > S.cfg.stale_s) return "stale";
    return "live";
  }
  function updateStatus() {
    const st = computeState(), f = S.frame, el = $("status"), banner = $("banner");
    S.state = st; el.dataset.state = st;
    const dom = S.cfg ? S.cfg.domain_id : "?";
    $("status-text").textContent = { connecting: "Connecting\u2026", disconnected: "Disconnected \u2013 reconnecting\u2026",
      nodata: "Connected \u00b7 no data", stale: "No data", live: "Live" }[st];
    let msg = "";
    if (st === "disconnected") msg = "Lost the connection to the dashboard node; retrying. The traces show the last data received.";
    else if (st === "nodata") msg = "No data yet: waiting for /ttbi/bridge/accel/* on ROS_DOMAIN_ID " + dom + " (start the twin or a replay).";
    else if (st === "stale") msg = "No data for " + Math.round(f.data_age_s) + " s: the source has stopped or finished. Showing the last run (run " + f.epoch + ").";
    banner.hidden = !msg;
    banner.textContent = msg;
    banner.className = "banner " + (st === "disconnected" ? "disconnected" : "nodata");
  }

  // ------------------------------------------------------------------ frames in
  function resetRun() {
    for (const ch of S.channels.values()) { ch.hist = C.newHist(); ch.spectrumKey = null; }
    S.wheelHists = []; S.wheelIds = ""; S.leadHist = C.newHist(); S.dispHists = new Map(); S.ifaceHist = C.newHist();
    S.analysis = null; S.analysisDirty = true; S.events = [];
    if (S.cfg) setView({ follow: true, all: false, width: S.view.width });
  }
  function put(hist, s) { if (s) C.histPut(hist, s.k0, s.mn, s.mx); }
  function onFrame(f) {
    if (f.full || f.epoch !== S.epoch) { resetRun(); S.epoch = f.epoch; }
    for (const a of f.accel) {
      const ch = channel(a.id);
      if (a.k0 !== undefined) C.histPut(ch.hist, a.k0, a.mn, a.mx);
      ch.info = a;
    }
    if (f.full) {                                     // a new run: the stations of another scenario go
      const ids = new Set(f.accel.map((a) => a.id));
      for (const [id, ch] of S.channels) if (!ids.has(id)) { ch.el.remove(); S.channels.delete(id); }
    }
    for (const d of f.disp) {
      if (!S.dispHists.has(d.id)) S.dispHists.set(d.id, C.newHist());
      put(S.dispHists.get(d.id), d.series);
    }
    const ids = (f.wheels.ids || []).join("|");
    if (ids !== S.wheelIds) { S.wheelIds = ids; S.wheelHists = f.wheels.ids.map(() => C.newHist()); }
    f.wheels.series.forEach((s, i) => { if (S.wheelHists[i]) put(S.wheelHists[i], s); });
    put(S.leadHist, f.wheels.lead);
    put(S.ifaceHist, f.interface.series);
    if ("analysis" in f) { S.analysis = f.analysis; S.analysisDirty = true; }
    if ("events" in f) S.events = f.events;
    f.events = S.events;                              // the markers, sent when they change
    if ("fused" in f) { S.fused = f.fused; S.fusedSeq = (S.fusedSeq || 0) + 1; }
    f.fused = S.fused;                                // the passes fused: sent when new, kept across runs
    f.recv_ms = performance.timeOrigin + performance.now();
    S.frame = f; S.frames++; S.lastFrameWall = Date.now();
    requestDraw();
  }
  function requestDraw() { if (!S.drawPending && S.frame) { S.drawPending = true; requestAnimationFrame(draw); } }

  // ------------------------------------------------------------------ drawing
  function updateTimeline(f, v) {
    const [first, head] = runBounds(f), sl = $("time-slider");
    sl.min = first.toFixed(4); sl.max = head.toFixed(4); sl.step = "any";
    if (document.activeElement !== sl) sl.value = v.t1.toFixed(4);
    $("view-label").textContent = "view " + v.t0.toFixed(3) + "\u2013" + v.t1.toFixed(3) + " s of " + first.toFixed(2) + "\u2013" + head.toFixed(2) + " s" +
      (S.view.all ? " (whole run)" : S.view.follow ? " (live)" : " (paused)");
    S.lastRange = v;
  }
  function updateFacts(f) {
    $("sim-time").textContent = f.head_t === null ? "\u2013" : f.head_t.toFixed(3) + " s";
    $("rate").textContent = f.rate_hz ? Math.round(f.rate_hz).toLocaleString("en-US") : "0";
    $("limit").textContent = f.limit + " m/s\u00b2";
    $("run").textContent = "#" + f.epoch;
    const sc = f.scenario;
    $("scenario").textContent = !sc ? "\u2013 (no --scenario)" : sc.applies ? sc.name : "not " + sc.name;
    $("scenario").title = sc && !sc.applies ? "the stations of this run are not those of " + sc.name : "";
    $("speed").textContent = f.speed_mps === null ? "\u2013" : (f.speed_mps * 3.6).toFixed(1) + " km/h";
    const an = S.analysis, vd = $("verdict");
    vd.textContent = !an || !an.verdict ? "\u2013" : an.verdict === "pass" ? "PASS" : "FAIL";
    vd.dataset.verdict = an && an.verdict ? an.verdict : "";
  }
  function draw() {
    S.drawPending = false;
    const f = S.frame;
    if (!f) return;
    const v = viewRange(f);
    updateFacts(f); updateTimeline(f, v);
    $("no-channels").hidden = f.accel.length > 0;
    const box = $("channels");
    f.accel.forEach((a, i) => {                       // cards in station order (x), as the node sorts them
      const ch = S.channels.get(a.id);
      if (box.children[i] !== ch.el) box.insertBefore(ch.el, box.children[i] || null);
      drawTrace(ch, f, v); updateCard(ch, f);
    });
    const an = S.analysis, fails = an ? an.channels.filter((c) => c.passed === false).length : 0;
    const rawOver = f.accel.filter((a) => a.over).length, es = $("exceed-summary");
    es.textContent = !f.accel.some((a) => a.n > 0) ? "" : (!an ? "EN 1990: analysing\u2026" : fails
      ? "EN 1990: " + fails + " of " + f.accel.length + " channels over " + f.limit + " m/s\u00b2"
      : "EN 1990: all " + f.accel.length + " channels within " + f.limit + " m/s\u00b2") +
      (rawOver ? " \u00b7 raw peak over the limit on " + rawOver : "");
    es.className = "exceed-summary " + (fails ? "bad" : rawOver ? "warn" : "ok");
    // the side panels and the table at most 10 times a second (the traces with every frame),
    // and at once when the view, the pointer or the analysis changed
    const now = performance.now(), key = panelKey(v);
    if (now - S.sideDrawn >= 100 || key !== S.sideKey || S.analysisDirty) {
      S.sideDrawn = now; S.sideKey = key;
      P.drawBridge(S, f, v); P.drawHistory(S, f); P.drawForces(S, f, v); P.drawDeflection(S, f, v); P.drawInterface(S, f, v);
      P.updateVerdict(S, f);
      S.shownAnalysis = S.analysis;                   // what the cards and the table show now
    }
    if (S.analysisDirty) { S.analysisDirty = false; P.updateLog(S, jumpTo); }
    updateStatus();
    $("footer").textContent = "buckets of " + (f.dt * 1e3).toFixed(2) + " ms (min/max) over the whole run (up to " + S.cfg.history_s +
      " s) \u00b7 " + S.cfg.frame_rate_hz + " frames/s \u00b7 frames received " + S.frames + " \u00b7 skipped by the node for this page " +
      (f.dropped || 0) + " \u00b7 samples this run " + f.run_samples.toLocaleString("en-US") + " \u00b7 node " + (S.cfg.node || "") +
      " \u00b7 ROS_DOMAIN_ID " + S.cfg.domain_id;
    if (BENCH) {
      let tmin = Infinity;
      for (const a of f.accel) tmin = Math.min(tmin, a.last_t === null ? -Infinity : a.last_t);
      S.drawLog.push([performance.timeOrigin + performance.now(), tmin, f.epoch, f.server_time * 1e3, f.recv_ms]);
      if (S.drawLog.length > 200000) S.drawLog.splice(0, 100000);
    }
  }

  // ------------------------------------------------------------------ controls
  function attachHover(cv, left, right) {             // the time under the pointer: train and markers follow it
    cv.addEventListener("mousemove", (ev) => {
      const r = cv.getBoundingClientRect(), v = S.lastRange;
      if (!v) return;
      const frac = (ev.clientX - r.left - left) / Math.max(1, r.width - left - right);
      S.hoverT = frac >= 0 && frac <= 1 ? v.t0 + frac * (v.t1 - v.t0) : null;
      requestDraw();
    });
    cv.addEventListener("mouseleave", () => { S.hoverT = null; requestDraw(); });
    cv.addEventListener("wheel", (ev) => {            // zoom about the pointer
      const v = S.lastRange;
      if (!v) return;
      ev.preventDefault();
      const r = cv.getBoundingClientRect(), frac = Math.min(1, Math.max(0, (ev.clientX - r.left - left) / Math.max(1, r.width - left - right)));
      const tm = v.t0 + frac * (v.t1 - v.t0), width = Math.min(S.cfg.history_s, Math.max(0.02, (v.t1 - v.t0) * (ev.deltaY > 0 ? 1.25 : 0.8)));
      setView({ all: false, follow: false, width, end: tm + (1 - frac) * width });
    }, { passive: false });
  }
  function zoom(factor) {
    const v = S.lastRange;
    if (!v) return;
    const width = Math.min(S.cfg.history_s, Math.max(0.02, (v.t1 - v.t0) * factor)), mid = (v.t0 + v.t1) / 2;
    setView(S.view.follow && !S.view.all ? { width } : { all: false, follow: false, width, end: mid + width / 2 });
  }
  function exportPng() {
    const a = document.createElement("a");
    a.href = P.pagePng(); a.download = "ttbi-dashboard-run" + (S.frame ? S.frame.epoch : 0) + ".png";
    document.body.appendChild(a); a.click(); a.remove();
  }
  function exportCsv(whole) {
    const v = S.lastRange, a = document.createElement("a");
    a.href = "/run.csv" + (whole || !v ? "" : "?t0=" + v.t0.toFixed(6) + "&t1=" + v.t1.toFixed(6));
    a.download = ""; document.body.appendChild(a); a.click(); a.remove();
  }
  S.exportPng = () => P.pagePng();
  S.viewRange = () => S.frame && viewRange(S.frame);
  S.panelsDrawn = () => !!S.frame && S.sideKey === panelKey(viewRange(S.frame));   // for tests: panels show the view

  function connect() {
    const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
    S.ws = ws;
    ws.onopen = () => { S.everConnected = true; S.reconnectDelay = 500; updateStatus(); };
    ws.onmessage = (ev) => {
      let m;
      try { m = JSON.parse(ev.data); } catch (e) { return; }
      if (m.type === "hello") {
        S.hello = m; S.cfg = m.config; S.epoch = null; S.frame = null;
        S.view.width = S.cfg.window_s;
        resetRun();
      } else if (m.type === "frame" && S.cfg) {
        onFrame(m);
      }
    };
    ws.onclose = () => {
      updateStatus();
      setTimeout(connect, S.reconnectDelay);
      S.reconnectDelay = Math.min(5000, S.reconnectDelay * 2);
    };
  }

  $("scale-btn").addEventListener("click", () => {
    S.scale = S.scale === "limit" ? "auto" : "limit";
    $("scale-btn").textContent = "Scale: " + S.scale;
    requestDraw();
  });
  $("reset-btn").addEventListener("click", () => {
    if (S.ws && S.ws.readyState === WebSocket.OPEN) S.ws.send(JSON.stringify({ type: "reset_stats" }));
  });
  $("pause-btn").addEventListener("click", () => {
    const v = S.lastRange;
    setView(S.view.follow || S.view.all ? { follow: false, all: false, end: v ? v.t1 : 0, width: v ? v.t1 - v.t0 : S.view.width }
      : { follow: true, all: false, width: S.cfg.window_s });
  });
  $("all-btn").addEventListener("click", () => setView({ all: !S.view.all, follow: true, width: S.view.all ? S.cfg.window_s : S.view.width }));
  $("zoom-in").addEventListener("click", () => zoom(0.5));
  $("zoom-out").addEventListener("click", () => zoom(2));
  $("time-slider").addEventListener("input", (ev) => setView({ follow: false, all: false, end: +ev.target.value }));
  $("png-btn").addEventListener("click", exportPng);
  $("csv-view-btn").addEventListener("click", () => exportCsv(false));
  $("csv-run-btn").addEventListener("click", () => exportCsv(true));
  for (const id of ["force-canvas", "defl-canvas", "iface-canvas"]) attachHover($(id), 44, 6);
  setInterval(updateStatus, 500);
  connect();
})();
