// TTBI bridge deck monitor: the side panels (the train on the span with the RSSI and its
// estimate, the RSSI's history over the passes fused, wheel-rail forces with their legend, deflection and interface-force histories, the
// EN 1990 verdict table, the exceedance log) and the PNG export. Drawn from the state the main
// script keeps (window.ttbi) for the time range in view `v` = {t0, t1, kLo, kHi, tc, live, hoverT}.
"use strict";

window.TTBIpanels = (function () {
  const C = window.TTBIcharts;
  const $ = (id) => document.getElementById(id);
  const fmt = (v, d) => (v === null || v === undefined || !isFinite(v)) ? "\u2013" : v.toFixed(d);

  // ------------------------------------------------------------------ the train on the span
  // Wheel positions at time v.tc: live, the last message; scrubbed, the leading wheel's position
  // then (its history) minus each wheel's offset behind it.
  function wheelsAt(S, f, v) {
    const wh = f.wheels;
    if (v.live || !wh.x || !wh.x.length) return { x: wh.x || [], contact: wh.contact || [], t: wh.t };
    const k = Math.floor(v.tc / f.dt + 1e-9), lead = C.histAt(S.leadHist, k);
    if (!lead) return { x: [], contact: [], t: v.tc };
    const contact = wh.offsets.map((_, i) => { const r = S.wheelHists[i] && C.histAt(S.wheelHists[i], k); return !r || r[0] > 0; });
    return { x: wh.offsets.map((o) => lead[1] - o), contact, t: v.tc };
  }
  function deflectionAt(S, f, v) {
    const k = Math.floor(v.tc / f.dt + 1e-9);
    return f.disp.filter((d) => d.x !== null).map((d) => {
      if (v.live) return { x: d.x, z: d.z === null ? null : d.z * 1e3 };
      const r = S.dispHists.get(d.id) && C.histAt(S.dispHists.get(d.id), k);
      return { x: d.x, z: r ? r[0] : null };
    }).filter((d) => d.z !== null);
  }

  function drawSpanMarkers(ctx, f, X, railY, w) {
    const sc = f.scenario, est = f.estimate;
    ctx.font = "10px DejaVu Sans, sans-serif"; ctx.textBaseline = "top";
    for (const r of (sc && sc.applies ? sc.rssi : [])) {        // the scenario's RSSI: a notch in the rail
      const x = X(r.position_m);
      ctx.fillStyle = "#fb923c"; ctx.beginPath(); ctx.moveTo(x - 5, railY + 4); ctx.lineTo(x + 5, railY + 4);
      ctx.lineTo(x, railY - 3); ctx.closePath(); ctx.fill();
      ctx.textAlign = "center"; ctx.fillText("RSSI x = " + r.position_m.toFixed(2) + " m", x, railY + 40);
    }
    if (est && !est.error && est.rssi_present && est.position_m !== null) {       // the inspection's estimate
      const s = Math.max(est.position_sigma_m || 0, 0), xa = X(est.position_m - s), xb = X(est.position_m + s);
      ctx.fillStyle = "rgba(250,204,21,0.28)"; ctx.fillRect(Math.min(xa, xb - 2), 22, Math.max(2, xb - xa), railY - 22);
      ctx.strokeStyle = "#facc15"; ctx.lineWidth = 1.5; ctx.beginPath();
      ctx.moveTo(X(est.position_m), 22); ctx.lineTo(X(est.position_m), railY); ctx.stroke();
      ctx.fillStyle = "#facc15"; ctx.textAlign = X(est.position_m) > w / 2 ? "right" : "left";
      ctx.fillText("estimate", X(est.position_m) + (ctx.textAlign === "left" ? 4 : -4), 24);
    }
  }
  function estimateText(est) {
    if (!est) return "RSSI estimate: none yet (" + "/ttbi/inspect/estimate)";
    const head = "RSSI estimate (pass " + est.pass_number + ", t = " + fmt(est.t, 3) + " s): ";
    if (est.error) return head + "not analysed: " + est.error;
    if (!est.rssi_present) return head + "no RSSI (score " + fmt(est.score, 2) + " below " + fmt(est.threshold, 2) + ")";
    return head + est.kind + " " + fmt(est.depth_m * 1e3, 2) + " \u00b1 " + fmt(est.depth_sigma_m * 1e3, 2) + " mm deep at x = " +
      fmt(est.position_m, 3) + " \u00b1 " + fmt(est.position_sigma_m, 3) + " m, " + fmt(est.length_m * 1e3, 0) + " mm long (score " +
      fmt(est.score, 2) + " / " + fmt(est.threshold, 2) + ")";
  }

  function drawBridge(S, f, v) {
    const cv = $("bridge-canvas"), { ctx, w, h } = C.fitCanvas(cv);
    ctx.clearRect(0, 0, w, h);
    const L = f.bridge_length_m;
    $("estimate-info").textContent = estimateText(f.estimate);
    if (!L) {
      ctx.fillStyle = "#8b9bb7"; ctx.font = "12px DejaVu Sans, sans-serif"; ctx.textAlign = "center";
      ctx.fillText("span length unknown (no displacement stations yet)", w / 2, h / 2);
      $("train-info").textContent = "\u2013";
      return;
    }
    const x0 = -0.45 * L, x1 = 1.45 * L, X = (x) => 10 + (x - x0) / (x1 - x0) * (w - 20);
    const railY = 88, deckTop = 92, deckH = 10;
    ctx.fillStyle = "#1b253c"; ctx.fillRect(0, deckTop + deckH + 24, w, h);
    ctx.fillStyle = "#2b3856"; ctx.fillRect(X(x0), deckTop, X(0) - X(x0), deckH + 24);
    ctx.fillRect(X(L), deckTop, X(x1) - X(L), deckH + 24);
    ctx.fillStyle = "#475569"; ctx.fillRect(X(0), deckTop, X(L) - X(0), deckH);
    ctx.fillStyle = "#64748b";
    for (const xs of [0, L]) {
      ctx.beginPath(); ctx.moveTo(X(xs), deckTop + deckH); ctx.lineTo(X(xs) - 7, deckTop + deckH + 12);
      ctx.lineTo(X(xs) + 7, deckTop + deckH + 12); ctx.closePath(); ctx.fill();
    }
    ctx.strokeStyle = "#94a3b8"; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(0, railY + 2); ctx.lineTo(w, railY + 2); ctx.stroke();
    const disp = deflectionAt(S, f, v);                         // mm, exaggerated below the deck
    const zref = Math.max(1e-6, ...f.disp.map((d) => 1e3 * Math.max(Math.abs(d.zmin || 0), Math.abs(d.zmax || 0))));
    if (disp.length) {
      const scale = 20 / zref, yb = deckTop + deckH + 4;
      ctx.strokeStyle = "#22d3ee"; ctx.lineWidth = 1.6; ctx.beginPath(); ctx.moveTo(X(0), yb);
      for (const d of disp) ctx.lineTo(X(d.x), yb - d.z * scale);
      ctx.lineTo(X(L), yb); ctx.stroke();
      ctx.fillStyle = "#67e8f9"; ctx.font = "10px DejaVu Sans, sans-serif"; ctx.textAlign = "left"; ctx.textBaseline = "top";
      ctx.fillText("deflection (exaggerated) now " + fmt(-Math.min(...disp.map((d) => d.z)), 2) + " mm, run max " + zref.toFixed(2) + " mm", 10, h - 13);
    }
    ctx.font = "9px DejaVu Sans, sans-serif"; ctx.textAlign = "center"; ctx.textBaseline = "top";
    const verdict = new Map(((S.analysis && S.analysis.channels) || []).map((c) => [c.id, c.passed]));
    for (const a of f.accel) {
      if (a.x === null) continue;
      ctx.fillStyle = verdict.get(a.id) === false ? "#ef4444" : a.over ? "#f59e0b" : a.n ? "#22c55e" : "#8b9bb7";
      ctx.fillRect(X(a.x) - 2, deckTop + 2, 4, 6);
      const m = /^span_(\d+)_(\d+)$/.exec(a.id);
      ctx.fillText(m ? m[1] + "/" + m[2] : a.id, X(a.x), deckTop + deckH + 13);
    }
    drawSpanMarkers(ctx, f, X, railY, w);
    const wh = wheelsAt(S, f, v), colours = C.wheelColours(f.wheels.ids || []);
    let onSpan = 0, lead = null;
    const cars = new Map();
    (f.wheels.ids || []).forEach((id, i) => { const c = C.carOf(id); if (!cars.has(c)) cars.set(c, []); if (i < wh.x.length) cars.get(c).push(i); });
    for (const [, idx] of cars) {
      if (!idx.length) continue;
      const xs = idx.map((i) => wh.x[i]), a = Math.min(...xs) - 2.5, b = Math.max(...xs) + 2.5;
      if (b > x0 && a < x1) {
        const xa = Math.max(X(a), 0), xb = Math.min(X(b), w);
        ctx.fillStyle = "rgba(56,189,248,0.13)"; ctx.strokeStyle = colours[idx[0]]; ctx.lineWidth = 1.4;
        ctx.fillRect(xa, 42, xb - xa, 34); ctx.strokeRect(xa, 42, xb - xa, 34);
      }
    }
    wh.x.forEach((x, i) => {
      if (x >= 0 && x <= L) onSpan++;
      if (lead === null || x > lead) lead = x;
      if (x < x0 || x > x1) return;
      ctx.beginPath(); ctx.arc(X(x), railY - 5, 5, 0, 2 * Math.PI);
      if (wh.contact[i]) { ctx.fillStyle = colours[i]; ctx.fill(); }
      else { ctx.strokeStyle = "#ef4444"; ctx.lineWidth = 2; ctx.stroke(); }
    });
    ctx.fillStyle = "#cbd5e1"; ctx.font = "10px DejaVu Sans, sans-serif"; ctx.textAlign = "left"; ctx.textBaseline = "top";
    ctx.fillText("x = 0", X(0) - 12, 6); ctx.textAlign = "right"; ctx.fillText("x = " + L.toFixed(1) + " m", X(L) + 16, 6);
    const n = wh.x.length;
    $("train-info").textContent = n
      ? (v.live ? "Live: " : "At t = " + fmt(v.tc, 3) + " s: ") + "leading wheel at x = " + lead.toFixed(2) + " m \u00b7 " +
        onSpan + " of " + n + " wheels on the span" + (v.live ? " \u00b7 t = " + fmt(wh.t, 3) + " s" : "")
      : "No wheel-rail force messages yet (/ttbi/contact/wheel_rail_force)";
  }

  // ------------------------------------------------------------------ the passes fused: the RSSI's history
  // From the inspection's latest FusedRssiEstimate (f.fused): each fused pass's depth at the fused
  // position (mm, +- its standard uncertainty) at the pass's end time (UTC), the fused depth, and
  // the depth's trend d(t) = d_mean + rate (t - t_mean) over the passes. The geometry drawn is kept
  // in S.historyPlot (for the tests: each point's pixel position and its numbers).
  const DAY_S = 86400;
  function utcLabel(t, step, span) {
    const iso = new Date(t * 1000).toISOString();                 // YYYY-MM-DDTHH:MM:SS.sssZ
    if (span >= 2 * DAY_S) return iso.slice(5, 10) + " " + iso.slice(11, 16);
    return step < 60 ? iso.slice(11, 19) : iso.slice(11, 16);
  }
  function timeStep(span, target) {                               // a round step of clock time, s
    const steps = [1, 2, 5, 10, 15, 30, 60, 120, 300, 600, 900, 1800, 3600, 7200, 10800, 21600, 43200, DAY_S,
      2 * DAY_S, 7 * DAY_S, 14 * DAY_S, 28 * DAY_S, 91 * DAY_S, 182 * DAY_S, 365 * DAY_S];
    const want = span / Math.max(1, target);
    return steps.find((s) => s >= want) || steps[steps.length - 1];
  }
  function rateText(rate_m_per_s) {
    const v = rate_m_per_s * DAY_S * 1e3;                         // mm/day
    return (v >= 0 ? "+" : "\u2212") + Math.abs(v).toFixed(3);
  }
  function fusedText(fu) {
    if (!fu) return "Fused estimate: none yet (/ttbi/inspect/fused)";
    const nums = fu.pass_numbers || [];
    const head = "Fused over " + fu.passes_fused + " of " + fu.passes_in_history + " passes kept" +
      (nums.length ? " (pass" + (nums.length > 1 ? "es " + nums[0] + "\u2013" + nums[nums.length - 1] : " " + nums[0]) + ")" : "") + ": ";
    if (fu.error) return head + "not fused: " + fu.error;
    if (!fu.rssi_present) return head + "no RSSI (score " + fmt(fu.score, 2) + " below " + fmt(fu.threshold, 2) + ")";
    if (fu.position_m === null) return head + "RSSI near x = " + fmt(fu.first_stage_position_m, 2) + " m (first stages only; score " +
      fmt(fu.score, 2) + " / " + fmt(fu.threshold, 2) + ")";
    return head + fu.kind + " at x = " + fmt(fu.position_m, 3) + " \u00b1 " + fmt(fu.position_sigma_m, 3) + " m, " +
      fmt(fu.depth_m * 1e3, 2) + " \u00b1 " + fmt(fu.depth_sigma_m * 1e3, 2) + " mm deep (95 %: " + fmt(fu.depth_min_m * 1e3, 2) + "\u2013" +
      fmt(fu.depth_max_m * 1e3, 2) + " mm), " + fmt(fu.length_m * 1e3, 0) + " mm long (score " + fmt(fu.score, 2) + " / " + fmt(fu.threshold, 2) + ")";
  }
  function trendText(fu) {
    if (!fu || fu.error || fu.position_m === null || !fu.rssi_present) return "Trend: \u2013";
    if (!fu.trend_passes) return "Trend: needs the depths of 3 passes at different times (" + fu.passes_fused + " fused)";
    return "Trend over " + fu.trend_passes + " passes: " + rateText(fu.trend_rate_m_per_s) + " \u00b1 " +
      (fu.trend_rate_sigma_m_per_s * DAY_S * 1e3).toFixed(3) + " mm/day, " + (fu.growing ? "GROWING" : "not growing") +
      " (p = " + fu.trend_p_value.toPrecision(2) + "; growth when p < " + fu.trend_alpha + ")";
  }
  function drawHistory(S, f) {
    const fu = f.fused, cv = $("history-canvas"), key = (S.fusedSeq || 0) + ":" + cv.clientWidth + ":" + cv.clientHeight;
    $("fused-info").textContent = fusedText(fu);
    const ti = $("trend-info");
    ti.textContent = trendText(fu);
    ti.classList.toggle("growing", !!(fu && fu.growing));
    if (key === S.historyKey) return;                              // redrawn when the message or the size changes
    S.historyKey = key;
    const { ctx, w, h } = C.fitCanvas(cv);
    const box = { left: 44, top: 6, pw: w - 54, ph: h - 22 };
    ctx.clearRect(0, 0, w, h);
    ctx.fillStyle = "#0c1426"; ctx.fillRect(box.left, box.top, box.pw, box.ph);
    const points = [];
    const ts = (fu && fu.pass_end_utc_s) || [];
    ts.forEach((t, i) => {
      const d = fu.pass_depth_m[i], s = fu.pass_depth_sigma_m[i];
      if (t !== null && d !== null) points.push({ pass: fu.pass_numbers[i], t, d: d * 1e3, s: (s || 0) * 1e3 });
    });
    const hasTrend = fu && fu.trend_passes > 0 && fu.trend_rate_m_per_s !== null && points.length > 0;
    if (!points.length) {
      S.historyPlot = { points: [], trend: null };
      C.noData(ctx, box, fu ? "no pass depth at the fused position" : "no passes fused yet");
      C.frameBox(ctx, box);
      return;
    }
    let t0 = Math.min(...points.map((p) => p.t)), t1 = Math.max(...points.map((p) => p.t));
    const padT = Math.max((t1 - t0) * 0.06, 30);
    t0 -= padT; t1 += padT;
    const dAt = (t) => (fu.trend_depth_at_mean_m + fu.trend_rate_m_per_s * (t - fu.trend_mean_utc_s)) * 1e3;
    const tFirst = Math.min(...points.map((p) => p.t)), tLast = Math.max(...points.map((p) => p.t));
    const ys = points.flatMap((p) => [p.d - p.s, p.d + p.s]).concat(hasTrend ? [dAt(tFirst), dAt(tLast)] : [])
      .concat(fu.depth_m !== null ? [fu.depth_m * 1e3] : []);
    let lo = Math.min(0, ...ys), hi = Math.max(...ys);
    const padD = Math.max((hi - lo) * 0.08, 0.01);
    lo -= lo < 0 ? padD : 0; hi += padD;
    const X = (t) => box.left + (t - t0) / (t1 - t0) * box.pw, Y = (d) => box.top + box.ph - (d - lo) / (hi - lo) * box.ph;
    const step = timeStep(t1 - t0, Math.max(2, Math.round(box.pw / 80)));
    ctx.font = "10px DejaVu Sans, sans-serif"; ctx.textAlign = "center"; ctx.textBaseline = "top";
    for (let t = Math.ceil(t0 / step) * step; t <= t1; t += step) {
      ctx.strokeStyle = "#1c2945"; ctx.lineWidth = 1; ctx.beginPath(); ctx.moveTo(X(t), box.top); ctx.lineTo(X(t), box.top + box.ph); ctx.stroke();
      ctx.fillStyle = "#7d8da8"; ctx.fillText(utcLabel(t, step, t1 - t0), X(t), box.top + box.ph + 2);
    }
    C.valueAxis(ctx, box, lo, hi, 3, 2);
    ctx.save(); ctx.beginPath(); ctx.rect(box.left, box.top, box.pw, box.ph); ctx.clip();
    if (fu.depth_m !== null) {                                     // the fused depth: all passes' evidence together
      ctx.strokeStyle = "#fde68a"; ctx.setLineDash([5, 3]); ctx.lineWidth = 1;
      ctx.beginPath(); ctx.moveTo(box.left, Y(fu.depth_m * 1e3)); ctx.lineTo(box.left + box.pw, Y(fu.depth_m * 1e3)); ctx.stroke();
      ctx.setLineDash([]);
    }
    let trend = null;
    if (hasTrend) {
      trend = { t0: tFirst, t1: tLast, d0: dAt(tFirst), d1: dAt(tLast), x0: X(tFirst), y0: Y(dAt(tFirst)), x1: X(tLast), y1: Y(dAt(tLast)) };
      ctx.strokeStyle = fu.growing ? "#ef4444" : "#94a3b8"; ctx.lineWidth = 2;
      ctx.beginPath(); ctx.moveTo(trend.x0, trend.y0); ctx.lineTo(trend.x1, trend.y1); ctx.stroke();
    }
    for (const p of points) {                                      // +- 1 sigma bars, then the points
      p.x = X(p.t); p.y = Y(p.d); p.yTop = Y(p.d + p.s); p.yBottom = Y(p.d - p.s);
      ctx.strokeStyle = "#facc15"; ctx.lineWidth = 1.2; ctx.beginPath();
      ctx.moveTo(p.x, p.yTop); ctx.lineTo(p.x, p.yBottom);
      ctx.moveTo(p.x - 3, p.yTop); ctx.lineTo(p.x + 3, p.yTop); ctx.moveTo(p.x - 3, p.yBottom); ctx.lineTo(p.x + 3, p.yBottom);
      ctx.stroke();
      ctx.fillStyle = "#facc15"; ctx.beginPath(); ctx.arc(p.x, p.y, 3.5, 0, 2 * Math.PI); ctx.fill();
    }
    ctx.restore();
    if (hasTrend) {
      ctx.fillStyle = fu.growing ? "#f87171" : "#cbd5e1"; ctx.textAlign = "left"; ctx.textBaseline = "top";
      ctx.fillText("trend " + rateText(fu.trend_rate_m_per_s) + " mm/day" + (fu.growing ? ", growing" : ""), box.left + 4, box.top + 2);
    }
    C.frameBox(ctx, box);
    S.historyPlot = { box, t0, t1, lo, hi, points, trend };
  }

  // ------------------------------------------------------------------ time histories
  function timeChart(cv, v, hists, colours, opts) {
    const { ctx, w, h } = C.fitCanvas(cv);
    const box = { left: 44, top: 5, pw: w - 50, ph: h - 20 };
    ctx.clearRect(0, 0, w, h);
    ctx.fillStyle = "#0c1426"; ctx.fillRect(box.left, box.top, box.pw, box.ph);
    const cols = Math.max(10, Math.floor(box.pw)), cs = hists.map((hh) => C.columns(hh, v.kLo, v.kHi, cols));
    let lo = Infinity, hi = -Infinity;
    for (const c of cs) if (c.any) { lo = Math.min(lo, c.vmin); hi = Math.max(hi, c.vmax); }
    for (const r of opts.refs || []) { lo = Math.min(lo, r.v); hi = Math.max(hi, r.v); }
    if (!isFinite(lo)) { lo = 0; hi = 1; }
    if (opts.zero) { lo = Math.min(lo, 0); hi = Math.max(hi, 0); }
    const pad = Math.max((hi - lo) * 0.08, Math.abs(hi) * 1e-3, 1e-6);
    lo -= pad; hi += pad;
    const X = (c) => box.left + (c + 0.5) * box.pw / cols, Y = (val) => box.top + box.ph - (val - lo) / (hi - lo) * box.ph;
    C.timeAxis(ctx, box, v.t0, v.t1, true);
    C.valueAxis(ctx, box, lo, hi, 3, opts.digits === undefined ? 3 : opts.digits);
    ctx.save(); ctx.beginPath(); ctx.rect(box.left, box.top, box.pw, box.ph); ctx.clip();
    for (const r of opts.refs || []) {
      ctx.strokeStyle = r.colour; ctx.setLineDash([5, 3]); ctx.lineWidth = 1;
      ctx.beginPath(); ctx.moveTo(box.left, Y(r.v)); ctx.lineTo(box.left + box.pw, Y(r.v)); ctx.stroke(); ctx.setLineDash([]);
      ctx.fillStyle = r.colour; ctx.font = "9px DejaVu Sans, sans-serif"; ctx.textAlign = "left"; ctx.textBaseline = "bottom";
      ctx.fillText(r.label, box.left + 3, Y(r.v) - 1);
    }
    cs.forEach((c, i) => { ctx.strokeStyle = colours[i]; ctx.lineWidth = 1; C.envelopePath(ctx, c, X, Y); ctx.stroke(); });
    ctx.restore();
    C.markers(ctx, box, v.t0, v.t1, opts.events, v.hoverT, opts.labels);
    if (!cs.some((c) => c.any)) C.noData(ctx, box);
    C.frameBox(ctx, box);
  }
  function legend(el, key, items) {
    if (el.dataset.key === key) return;
    el.dataset.key = key;
    el.innerHTML = "";
    for (const [label, colour] of items) {
      const s = document.createElement("span"), sw = document.createElement("i");
      sw.style.background = colour; s.appendChild(sw); s.appendChild(document.createTextNode(label)); el.appendChild(s);
    }
  }
  function drawForces(S, f, v) {
    const ids = f.wheels.ids || [], colours = C.wheelColours(ids);
    timeChart($("force-canvas"), v, S.wheelHists, colours, { events: f.events, labels: true, digits: 0 });
    legend($("force-legend"), ids.join("|"), ids.map((id, i) => [id, colours[i]]));
    const wh = f.wheels;
    $("force-info").textContent = wh.f && wh.f.length
      ? "now: max " + (Math.max(...wh.f) / 1e3).toFixed(1) + " kN \u00b7 run: max " + fmt(wh.fmax / 1e3, 1) + " kN (t = " + fmt(wh.fmax_t, 3) +
        " s), min " + fmt(wh.fmin / 1e3, 1) + " kN" + (wh.fmin !== null && wh.fmin <= 0 ? " (contact lost, t = " + fmt(wh.fmin_t, 3) + " s)" : "") +
        " \u00b7 " + wh.contact.filter(Boolean).length + "/" + wh.f.length + " wheels in contact"
      : "\u2013";
  }
  function drawDeflection(S, f, v) {
    const ds = f.disp, colours = ds.map((_, i) => C.stationColour(i, ds.length));
    timeChart($("defl-canvas"), v, ds.map((d) => S.dispHists.get(d.id) || C.newHist()), colours,
              { events: f.events, zero: true, digits: 2 });
    legend($("defl-legend"), ds.map((d) => d.id).join("|"), ds.map((d, i) => [d.id, colours[i]]));
  }
  function drawInterface(S, f, v) {
    const sc = f.scenario, it = f.interface, tw = sc && sc.applies && sc.track_weight_n ? sc.track_weight_n / 1e3 : null;
    const refs = tw ? [{ v: tw, colour: "#94a3b8", label: "track weight " + tw.toFixed(1) + " kN" }] : [];
    timeChart($("iface-canvas"), v, [S.ifaceHist], ["#f472b6"], { events: f.events, refs, digits: 0 });
    $("iface-info").textContent = it.total_n === null ? "No /ttbi/bridge/interface_force messages (ballasted track only)"
      : "now " + (it.total_n / 1e3).toFixed(1) + " kN" + (tw ? " (train " + (it.total_n / 1e3 - tw).toFixed(1) + " kN)" : "") +
        " \u00b7 run max " + fmt(it.max_n / 1e3, 1) + " kN at t = " + fmt(it.max_t, 3) + " s";
  }

  // ------------------------------------------------------------------ verdict and exceedances
  function updateVerdict(S, f) {
    const body = $("summary").querySelector("tbody"), an = S.analysis, rows = [];
    const byId = new Map(((an && an.channels) || []).map((c) => [c.id, c])), disp = new Map(f.disp.map((d) => [d.id, d]));
    for (const a of f.accel) {
      const c = byId.get(a.id), d = disp.get(a.id), cls = [];
      if (a.over) cls.push("over");
      if (c && c.passed === false) cls.push("fail");
      const verdict = !c || c.passed === null ? "\u2013" : c.passed ? "PASS" : "FAIL";
      rows.push("<tr class=\"" + cls.join(" ") + "\"><td></td><td>" + fmt(a.x, 2) + "</td><td>" + fmt(a.peak, 3) + "</td><td>" +
        fmt(c && c.filtered_peak, 3) + "</td><td>" + fmt(c && c.filtered_peak_t, 3) + "</td><td>" +
        (c && c.filtered_peak !== null ? Math.round(100 * c.filtered_peak / f.limit) + " %" : "\u2013") +
        "</td><td class=\"verdict\">" + verdict + "</td><td>" + (d && d.zmin !== null ? (-d.zmin * 1e3).toFixed(3) : "\u2013") + "</td></tr>");
    }
    body.innerHTML = rows.join("");
    f.accel.forEach((a, i) => { body.rows[i].cells[0].textContent = a.id; body.rows[i].dataset.channel = a.id; });
    $("verdict-info").textContent = an
      ? "EN 1990 A2: peak of the acceleration low-pass filtered at max(30 Hz, 1.5 f1, f3) = " + an.cutoff_hz.toFixed(1) +
        " Hz (f1 = " + an.f1_hz.toFixed(2) + " Hz, f3 = " + an.f3_hz.toFixed(1) + " Hz: " + an.frequency_source + "), limit " +
        an.limit + " m/s\u00b2; raw = unfiltered. Analysed " + an.run_samples.toLocaleString("en-US") + " samples (all stations)."
      : "EN 1990 A2 verdict: waiting for the first analysis of the run.";
    updateIdentified(an);
  }
  // The frequencies identified from measured passes (--identified), beside the model's.
  function updateIdentified(an) {
    const el = $("identified-info"), id = an && an.identified;
    el.hidden = !id;
    if (!id) return;
    const model = an.model_hz || [];
    const parts = id.modes.map((m) => "f" + m.mode + " = " + m.frequency_hz.toFixed(3) + " \u00b1 " + m.sigma_hz.toPrecision(2) +
      " Hz" + (m.mode <= model.length ? " (model " + model[m.mode - 1].toFixed(3) + " Hz, " +
      (100 * (m.frequency_hz / model[m.mode - 1] - 1)).toFixed(2) + " %)" : "") + (m.identified ? "" : " not identified"));
    el.textContent = "Identified from " + id.passes + " measured pass" + (id.passes === 1 ? "" : "es") +
      " (free vibration after the train): " + parts.join(", ") + ".";
  }
  function updateLog(S, jump) {
    const an = S.analysis, body = $("exceed-log").querySelector("tbody");
    const entries = (an && an.exceedances) || [];
    body.innerHTML = "";
    for (const e of entries) {
      const tr = body.insertRow();
      tr.className = e.kind === "raw" ? "raw" : "filtered";
      for (const text of [fmt(e.t0, 3) + "\u2013" + fmt(e.t1, 3), e.station, e.kind, fmt(e.peak, 3), fmt(e.peak_t, 3)]) tr.insertCell().textContent = text;
      tr.addEventListener("click", () => jump(e.peak_t));
    }
    $("exceed-count").textContent = !an ? "" : an.exceedance_count ? an.exceedance_count + " stretch" + (an.exceedance_count > 1 ? "es" : "") + " over " + an.limit + " m/s\u00b2"
      : "none: |a| within " + an.limit + " m/s\u00b2 everywhere";
  }

  // ------------------------------------------------------------------ PNG export
  // The page as one PNG: every canvas where it is, and the text of the headings, values and tables.
  function pagePng() {
    const W = document.documentElement.scrollWidth, H = document.documentElement.scrollHeight;
    const out = document.createElement("canvas");
    out.width = W; out.height = H;
    const ctx = out.getContext("2d");
    ctx.fillStyle = getComputedStyle(document.body).backgroundColor || "#0b1220"; ctx.fillRect(0, 0, W, H);
    for (const el of document.querySelectorAll(".card, .panel, .topbar, .timeline")) {
      const r = el.getBoundingClientRect(), cs = getComputedStyle(el);
      ctx.fillStyle = cs.backgroundColor; ctx.fillRect(r.left + scrollX, r.top + scrollY, r.width, r.height);
    }
    for (const cv of document.querySelectorAll("canvas")) {
      const r = cv.getBoundingClientRect();
      if (r.width && r.height) ctx.drawImage(cv, r.left + scrollX, r.top + scrollY, r.width, r.height);
    }
    const sel = "h1, h2, .sub, dt, dd, .card-head span, .stat label, .stat .v, .info, th, td, .legend span, #exceed-summary, .badge, #view-label";
    for (const el of document.querySelectorAll(sel)) {
      const r = el.getBoundingClientRect(), cs = getComputedStyle(el), text = el.childElementCount && !el.matches("td, th") ? (el.firstChild && el.firstChild.nodeType === 3 ? el.firstChild.textContent : "") : el.textContent;
      if (!text || !r.width || cs.visibility === "hidden" || el.closest("[hidden]")) continue;
      ctx.font = cs.fontWeight + " " + cs.fontSize + " " + cs.fontFamily; ctx.fillStyle = cs.color; ctx.textBaseline = "middle";
      ctx.textAlign = cs.textAlign === "right" ? "right" : "left";
      ctx.fillText(text.trim(), (ctx.textAlign === "right" ? r.right : r.left) + scrollX, r.top + r.height / 2 + scrollY, r.width + 40);
    }
    return out.toDataURL("image/png");
  }

  return { drawBridge, drawHistory, drawForces, drawDeflection, drawInterface, updateVerdict, updateLog, pagePng, estimateText,
    fusedText, trendText };
})();
