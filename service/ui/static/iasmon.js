/* iasmon pages: draws every <div class="plot" data-plot=...> with uPlot from the page's inline JSON,
 * and sends the browser upload with a progress bar. No network beyond the service itself. */
(function () {
  "use strict";
  // the verdict list comes from the page (rendered from diagnostics.verdicts), never copied here
  var verdictNode = document.getElementById("iasmon-verdicts");
  var VERDICTS = verdictNode ? JSON.parse(verdictNode.textContent) : [];
  var MAP_LABELS = ["0.5x", "1x", "1.5x", "2x", "1fd", "2fd", "5fd"];
  var MAP_COLOURS = ["#1565c0", "#c62828", "#2e7d32", "#6a1b9a", "#ef6c00", "#00838f", "#5d4037"];
  var COLOURS = {normal: "#2e7d32", misfire: "#c62828", crack: "#6a1b9a", "misfire+crack": "#e65100",
                 "baseline-mismatch": "#a1887f", "no-baseline": "#757575"};
  window.iasmonPlots = [];

  function data(el) {
    var node = document.getElementById(el.dataset.source);
    return JSON.parse(node.textContent);
  }
  function utc(ts) { return uPlot.tzDate(new Date(ts * 1e3), "Etc/UTC"); }
  function fmtTicks(u, ticks) {
    return ticks.map(function (v) { return v == null ? "" : String(+v.toPrecision(3)); });
  }
  function width(el) { return Math.max(320, el.clientWidth || 900); }
  function pos(v) { return v == null || !(v > 0) ? null : v; }
  function pointsOnly(label, colour, size, fill) {
    return {label: label, stroke: colour, fill: fill || colour, paths: function () { return null; },
            points: {show: true, size: size, stroke: colour, fill: fill || colour}};
  }

  // Labels of the diagnostic components, staggered over up to LABEL_ROWS rows so that none overlaps
  // another (a label that finds no free row is left to the legend, shown on hover).
  var LABEL_ROWS = 5;
  function labelRows(ctx, items, pad) {
    var ends = [];
    return items.map(function (it) {
      var w = ctx.measureText(it.text).width, left = it.x - w / 2;
      for (var r = 0; r < LABEL_ROWS; r++) {
        if (ends[r] === undefined || left > ends[r] + pad) { ends[r] = it.x + w / 2; return r; }
      }
      return -1;
    });
  }
  // A log axis floor a decade below the smallest band edge or component, or the spectrum's noise
  // floor (its median bin), whichever is lower — never the 1e-6 of a bin that happens to be empty.
  function logFloor(comps, amps) {
    var small = Infinity;
    comps.forEach(function (c) {
      [c.value_deg_s, c.band ? c.band.min : null, c.threshold].forEach(function (v) { if (pos(v)) { small = Math.min(small, v); } });
    });
    var finite = amps.filter(function (v) { return pos(v); }).sort(function (a, b) { return a - b; });
    var noise = finite.length ? finite[Math.floor(finite.length / 2)] : Infinity;
    var lo = Math.min(small, noise);
    return isFinite(lo) ? lo / 10 : 1e-3;
  }

  function spectrum(el, d) {
    var comps = d.components.slice().sort(function (a, b) { return a.order - b.order; });
    if (!d.spectrum.orders.length) { return noData(el, "No spectrum: the record gave no IAS."); }
    var floor = logFloor(comps, d.spectrum.amps_deg_s);
    var table = uPlot.join([
      [d.spectrum.orders, d.spectrum.amps_deg_s.map(pos)],
      [comps.map(function (c) { return c.order; }),
       comps.map(function (c) { return pos(c.value_deg_s); }),
       comps.map(function (c) { return c.band ? pos(c.band.min) : null; }),
       comps.map(function (c) { return c.band ? pos(c.band.max) : null; }),
       comps.map(function (c) { return pos(c.threshold); })]
    ]);
    var drawBands = function (u) {
      var ctx = u.ctx, dpr = devicePixelRatio, half = 5 * dpr;
      ctx.save();
      ctx.font = (10 * dpr) + "px sans-serif";
      ctx.textAlign = "center";
      var shown = [];
      comps.forEach(function (c) {
        var x = u.valToPos(c.order, "x", true);
        if (x < u.bbox.left || x > u.bbox.left + u.bbox.width) { return; }
        shown.push({x: x, text: c.label});
        if (c.band && pos(c.band.min) && pos(c.band.max)) {  // the band as a box at the component
          var y0 = u.valToPos(c.band.max, "y", true), y1 = u.valToPos(c.band.min, "y", true);
          ctx.fillStyle = c.exceeded ? "rgba(198,40,40,0.25)" : "rgba(46,125,50,0.25)";
          ctx.strokeStyle = c.exceeded ? "#c62828" : "#2e7d32";
          ctx.lineWidth = dpr;
          ctx.fillRect(x - half, y0, 2 * half, Math.max(y1 - y0, dpr));
          ctx.strokeRect(x - half, y0, 2 * half, Math.max(y1 - y0, dpr));
        }
        if (pos(c.threshold)) {  // the threshold as a red tick across it
          var yt = u.valToPos(c.threshold, "y", true);
          ctx.strokeStyle = "#c62828";
          ctx.lineWidth = 2 * dpr;
          ctx.beginPath(); ctx.moveTo(x - 1.6 * half, yt); ctx.lineTo(x + 1.6 * half, yt); ctx.stroke();
        }
      });
      var rows = labelRows(ctx, shown, 4 * dpr);
      ctx.fillStyle = "#333";
      var boxes = [];
      shown.forEach(function (it, k) {
        if (rows[k] < 0) { return; }
        var w = ctx.measureText(it.text).width;
        ctx.fillText(it.text, it.x, u.bbox.top + (10 + 11 * rows[k]) * dpr);
        boxes.push({text: it.text, row: rows[k], x0: it.x - w / 2, x1: it.x + w / 2});
      });
      el.dataset.labelBoxes = JSON.stringify(boxes);  // where each label went (canvas pixels), for the tests
      el.dataset.labelRows = String(Math.max.apply(null, rows.concat([0])) + 1);
      el.dataset.labelsHidden = String(rows.filter(function (r) { return r < 0; }).length);
      ctx.restore();
    };
    var hidden = function (label, colour) {
      return {label: label, stroke: colour, paths: function () { return null; }, points: {show: false}};
    };
    return new uPlot({
      width: width(el), height: 380, title: "Order spectrum",
      scales: {x: {time: false}, y: {distr: 3, range: function (u, lo, hi) {
        // room above the data for the label rows (a log axis: a factor per row)
        return [floor, Math.max(hi || floor * 10, floor * 10) * Math.pow(10, 0.3 * LABEL_ROWS)];
      }}},
      axes: [{label: "crankshaft order"},
             {label: "amplitude, °/s", size: 60,
              values: function (u, ticks) { return ticks.map(function (v) { return v == null ? "" : String(+v.toPrecision(2)); }); }}],
      series: [{label: "order", value: function (u, v) { return v == null ? "–" : v.toFixed(3); }},
               {label: "IAS amplitude", stroke: "#1565c0", width: 1, spanGaps: true},
               pointsOnly("component", "#000", 6),
               hidden("band min", "#2e7d32"),
               hidden("band max", "#2e7d32"),
               hidden("threshold", "#c62828")],
      hooks: {draw: [drawBands]}
    }, table, el);
  }

  function waveform(el, d) {
    var w = d.waveform;
    if (!w || !w.time_s.length) { return noData(el, "No waveform: the record is shorter than one engine cycle."); }
    var table = uPlot.join([
      [w.time_s, w.ias_deg_s, w.smooth_deg_s],
      [w.peaks.map(function (p) { return p[0]; }), w.peaks.map(function (p) { return p[1]; })],
      [w.troughs.map(function (p) { return p[0]; }), w.troughs.map(function (p) { return p[1]; })]
    ]);
    return new uPlot({
      width: width(el), height: 320, title: "IAS waveform",
      scales: {x: {time: false}},
      axes: [{label: "time, s"}, {label: "IAS, °/s", size: 60, values: fmtTicks}],
      series: [{label: "t, s"},
               {label: "IAS", stroke: "#9e9e9e", width: 1, spanGaps: true},
               {label: "smooth", stroke: "#1565c0", width: 2, spanGaps: true},
               pointsOnly("peaks", "#c62828", 9),
               pointsOnly("troughs", "#6a1b9a", 9)]
    }, table, el);
  }

  // A line must not join recordings across a long pause: a null row goes in every gap longer than
  // GAP_FACTOR times the median spacing (uPlot breaks a line at a null).
  var GAP_FACTOR = 4;
  function breakGaps(cols) {
    var t = cols[0], n = t.length;
    if (n < 3) { return cols; }
    var steps = [];
    for (var i = 1; i < n; i++) { steps.push(t[i] - t[i - 1]); }
    var med = steps.slice().sort(function (a, b) { return a - b; })[Math.floor(steps.length / 2)];
    if (!(med > 0)) { return cols; }
    var out = cols.map(function () { return []; });
    for (var k = 0; k < n; k++) {
      if (k > 0 && t[k] - t[k - 1] > GAP_FACTOR * med) {
        out[0].push((t[k] + t[k - 1]) / 2);
        for (var c = 1; c < cols.length; c++) { out[c].push(null); }
      }
      for (var c2 = 0; c2 < cols.length; c2++) { out[c2].push(cols[c2][k]); }
    }
    return out;
  }
  function anyValue(xs) { return xs.some(function (v) { return v != null; }); }
  // An empty plot says so (no bare frame).
  function noData(el, text) {
    el.classList.add("empty");
    el.textContent = "";
    var p = document.createElement("p");
    p.className = "no-data";
    p.textContent = text;
    el.appendChild(p);
    return null;
  }

  function timeline(el, d) {
    var tr = d[el.dataset.key];
    if (!tr || !tr.t.length) { return noData(el, "No data yet: no recording of this sensor in these dates."); }
    var series = [{label: "recorded"}];
    var cols = [tr.t];
    VERDICTS.forEach(function (v, i) {
      cols.push(tr.verdict.map(function (x) { return x === v ? i : null; }));
      series.push(pointsOnly(v, COLOURS[v] || "#455a64", 8));
    });
    return new uPlot({
      width: width(el), height: 200, title: "Verdicts (recorded time, UTC)", tzDate: utc,
      scales: {y: {range: [-0.5, VERDICTS.length - 0.5]}},
      axes: [{}, {values: function (u, ticks) { return ticks.map(function (t) { return VERDICTS[t] || ""; }); },
                  splits: function () { return VERDICTS.map(function (v, i) { return i; }); }, size: 120}],
      series: series
    }, cols, el);
  }

  // Bars between two series at each x (a band at each recording or grid speed) and ticks at a third.
  function barsHook(lo, hi, tick, halfPx) {
    return function (u) {
      var ctx = u.ctx, dpr = devicePixelRatio, half = halfPx * dpr;
      ctx.save();
      for (var i = 0; i < u.data[0].length; i++) {
        var x = u.valToPos(u.data[0][i], "x", true);
        var a = u.data[lo][i], b = u.data[hi][i];
        if (a != null && b != null) {
          var y0 = u.valToPos(b, "y", true), y1 = u.valToPos(a, "y", true);
          ctx.fillStyle = "rgba(46,125,50,0.22)";
          ctx.strokeStyle = "#2e7d32";
          ctx.lineWidth = dpr;
          ctx.fillRect(x - half, y0, 2 * half, Math.max(y1 - y0, dpr));
          ctx.strokeRect(x - half, y0, 2 * half, Math.max(y1 - y0, dpr));
        }
        var th = tick == null ? null : u.data[tick][i];
        if (th != null) {
          var yt = u.valToPos(th, "y", true);
          ctx.strokeStyle = "#c62828";
          ctx.lineWidth = 2 * dpr;
          ctx.beginPath(); ctx.moveTo(x - 1.5 * half, yt); ctx.lineTo(x + 1.5 * half, yt); ctx.stroke();
        }
      }
      ctx.restore();
    };
  }
  function hiddenSeries(label, colour) {
    return {label: label, stroke: colour, paths: function () { return null; }, points: {show: false}};
  }

  function trend(el, d) {
    var tr = d[el.dataset.key];
    if (!tr || !tr.t.length || !anyValue(tr.value)) {
      return noData(el, "No data yet: no recording of this sensor measured " + el.dataset.key + " in these dates.");
    }
    var cols = breakGaps([tr.t, tr.band_min, tr.band_max, tr.threshold, tr.value]);
    return new uPlot({
      width: width(el), height: 260, title: el.dataset.key + " [" + tr.unit + "] (recorded time, UTC)", tzDate: utc,
      axes: [{}, {label: tr.unit, size: 60, values: fmtTicks}],
      series: [{label: "recorded"},
               hiddenSeries("band min", "#2e7d32"),
               hiddenSeries("band max", "#2e7d32"),
               hiddenSeries("threshold", "#c62828"),
               {label: el.dataset.key, stroke: "#1565c0", width: 1.5, points: {show: true, size: 5}}],
      hooks: {draw: [barsHook(1, 2, 3, 3)]}
    }, cols, el);
  }

  function speed(el, d) {
    var tr = d[el.dataset.key];
    if (!tr || !tr.t.length || !anyValue(tr.crank_hz)) {
      return noData(el, "No data yet: no recording of this sensor gave a crank speed in these dates.");
    }
    return new uPlot({
      width: width(el), height: 220, title: "Crank speed, Hz (recorded time, UTC)", tzDate: utc,
      axes: [{}, {label: "Hz", size: 60, values: fmtTicks}],
      series: [{label: "recorded"},
               {label: "crank speed, Hz", stroke: "#1565c0", width: 1.5, points: {show: true, size: 5}}]
    }, breakGaps([tr.t, tr.crank_hz]), el);
  }

  function margin(el, d) {
    var names = Object.keys(d).filter(function (k) { return anyValue(d[k].to_threshold || []); });
    if (!names.length) {
      return noData(el, "No data yet: no recording of this sensor was judged against a baseline in these dates.");
    }
    var table = uPlot.join(names.map(function (k) { return breakGaps([d[k].t, d[k].to_threshold]); }));
    var series = [{label: "recorded"}];
    names.forEach(function (k, i) {
      series.push({label: k + " ÷ threshold", stroke: MAP_COLOURS[i % MAP_COLOURS.length], width: 1.5,
                   points: {show: true, size: 5}});
    });
    var unity = function (u) {  // the threshold itself: value ÷ threshold = 1
      var ctx = u.ctx, y = u.valToPos(1, "y", true);
      ctx.save();
      ctx.strokeStyle = "#c62828"; ctx.lineWidth = devicePixelRatio; ctx.setLineDash([6 * devicePixelRatio, 4 * devicePixelRatio]);
      ctx.beginPath(); ctx.moveTo(u.bbox.left, y); ctx.lineTo(u.bbox.left + u.bbox.width, y); ctx.stroke();
      ctx.restore();
    };
    return new uPlot({
      width: width(el), height: 260, title: "Value ÷ threshold (1: at the threshold; recorded time, UTC)", tzDate: utc,
      scales: {y: {range: function (u, lo, hi) { return [Math.min(0, lo), Math.max(1.2, hi * 1.05)]; }}},
      axes: [{}, {label: "÷ threshold", size: 60, values: fmtTicks}],
      series: series,
      hooks: {draw: [unity]}
    }, table, el);
  }

  function baseline(el, d) {
    var b = d[el.dataset.key];
    if (!b || !b.speed_hz.length) { return noData(el, "No bands of " + el.dataset.key + " in this baseline."); }
    var thr = b.threshold || b.speed_hz.map(function () { return null; });
    return new uPlot({
      width: width(el), height: 300,
      title: el.dataset.key + " [" + b.unit + "]" + (b.threshold ? " — " + b.rule + " rule, alarms " + b.direction + " the red threshold" : " — not judged by the rules"),
      scales: {x: {time: false, range: function (u, lo, hi) { return [lo - 2, hi + 2]; }}},
      axes: [{label: "crank speed, Hz"}, {label: b.unit, size: 60, values: fmtTicks}],
      series: [{label: "Hz"},
               hiddenSeries("min", "#2e7d32"),
               {label: "mean", stroke: "#1565c0", dash: [4, 3], points: {show: true, size: 6, fill: "#1565c0"}},
               hiddenSeries("max", "#2e7d32"),
               {label: "threshold", stroke: "#c62828", width: 2, points: {show: true, size: 6, fill: "#c62828"}}],
      hooks: {draw: [barsHook(1, 3, null, 7)]}
    }, [b.speed_hz, b.min, b.mean, b.max, thr], el);
  }


  function ordermap(el, d) {
    var m = d.order_map;
    if (!m || !m.crank_hz.length) { return noData(el, "No order map: too few windows of the record."); }
    var labels = MAP_LABELS.filter(function (l) { return l in m.components; });
    // uPlot wants ascending x: a run-down's rows are drawn in order of speed
    var idx = m.crank_hz.map(function (_, i) { return i; }).sort(function (a, b) { return m.crank_hz[a] - m.crank_hz[b]; });
    var series = [{label: "crank Hz", value: function (u, v) { return v == null ? "–" : v.toFixed(3); }}];
    labels.forEach(function (l, i) {
      series.push({label: l, stroke: MAP_COLOURS[i % MAP_COLOURS.length], width: 1.5, points: {show: true, size: 4}});
    });
    return new uPlot({
      width: width(el), height: 300, title: "Order map: components against crank speed",
      scales: {x: {time: false}},
      axes: [{label: "crank speed, Hz"}, {label: "°/s", size: 60, values: fmtTicks}],
      series: series
    }, [idx.map(function (i) { return m.crank_hz[i]; })].concat(labels.map(function (l) {
      return idx.map(function (i) { return m.components[l][i]; });
    })), el);
  }

  var KINDS = {spectrum: spectrum, waveform: waveform, timeline: timeline, trend: trend, baseline: baseline,
               ordermap: ordermap, speed: speed, margin: margin};

  function drawAll() {
    var cache = {};
    Array.prototype.forEach.call(document.querySelectorAll("div.plot[data-plot]"), function (el) {
      var src = el.dataset.source;
      if (!(src in cache)) { cache[src] = data(el); }
      draw(el, cache[src]);
    });
    document.body.dataset.plotsReady = "1";
  }
  function draw(el, d) {
    var u = KINDS[el.dataset.plot](el, d);
    if (u === null) { el.dataset.series = "0"; el.dataset.points = "0"; return; }  // "no data yet"
    el.dataset.series = String(u.series.length - 1);
    el.dataset.points = String(u.data[0].length);
    window.iasmonPlots.push({id: el.id, kind: el.dataset.plot, series: u.series.length - 1, plot: u});
  }

  // The baseline page: each plot's feature selector redraws it with another feature.
  function selectors() {
    Array.prototype.forEach.call(document.querySelectorAll("select.band-feature"), function (sel) {
      sel.addEventListener("change", function () {
        var el = document.getElementById(sel.dataset.for);
        window.iasmonPlots = window.iasmonPlots.filter(function (p) {
          if (p.id === el.id) { p.plot.destroy(); return false; }
          return true;
        });
        el.textContent = "";
        el.classList.remove("empty");
        el.dataset.key = sel.value;
        draw(el, data(el));
      });
    });
  }

  // Setup forms (form[data-script]) go to the service as JSON with the CSRF token; the answer is a page
  // to open ({url}), a job to follow ({status_url}), or a problem body whose detail is shown as a sentence.
  function put(obj, path, v) {
    var keys = path.split("."), o = obj;
    for (var i = 0; i < keys.length - 1; i++) {
      if (o[keys[i]] === undefined) { o[keys[i]] = /^\d+$/.test(keys[i + 1]) ? [] : {}; }
      o = o[keys[i]];
    }
    o[keys[keys.length - 1]] = v;
  }
  function formBody(form) {
    var out = {};
    Array.prototype.forEach.call(form.elements, function (el) {
      if (!el.name || el.disabled || el.name === "csrf_token" || el.type === "submit") { return; }
      if (el.dataset.split) {  // "asset/sensor" in one select
        var parts = el.value.split("/");
        el.dataset.split.split(",").forEach(function (k, i) { put(out, k, parts[i]); });
        return;
      }
      var v;
      if (el.type === "checkbox") { v = el.checked; }
      else if (el.dataset.list === "number") {
        v = el.value.split(/[\s,;]+/).filter(Boolean).map(Number);
      } else if (el.value === "") {
        if (el.dataset.empty !== "null") { return; }
        v = null;
      } else if (el.type === "number") { v = Number(el.value); }
      else { v = el.value; }
      put(out, el.name, v);
    });
    if (Array.isArray(out.sensors)) {  // an optional sensor left without a name is not sent
      out.sensors = out.sensors.filter(function (s) { return s && s.name; });
    }
    return out;
  }
  function say(node, text, cls) {  // a sentence in a status node, marked as an error or not (its own classes kept)
    if (!node) { return; }
    node.textContent = text;
    node.classList.toggle("error", cls === "error");
  }
  function follow(url, statusNode, bar) {
    if (bar) { bar.hidden = false; }
    var tick = function () {
      fetch(url, {credentials: "same-origin", headers: {"Accept": "application/json"}}).then(function (r) {
        return r.json().then(function (b) { return {ok: r.ok, body: b}; });
      }).then(function (res) {
        if (!res.ok) { say(statusNode, "The job cannot be followed: " + (res.body.detail || "error"), "error"); return; }
        var job = res.body;
        if (bar) { bar.value = Math.round(100 * job.progress); }
        say(statusNode, job.sentence, job.status === "failed" ? "error" : "job-" + job.status);
        statusNode.dataset.jobStatus = job.status;
        if (job.status === "succeeded" || job.status === "failed") {
          if (bar) { bar.value = job.status === "succeeded" ? 100 : bar.value; }
          if (job.baseline_url) {
            var a = document.createElement("a");
            a.href = job.baseline_url; a.textContent = " open baseline #" + job.baseline_id; a.className = "job-result";
            statusNode.appendChild(a);
          }
          return;
        }
        window.setTimeout(tick, 1000);
      }).catch(function () { say(statusNode, "The job cannot be followed (network); reload the page.", "error"); });
    };
    tick();
  }
  function scriptForm(form) {
    form.addEventListener("submit", function (ev) {
      ev.preventDefault();
      var statusNode = form.querySelector(".status"), bar = form.querySelector("progress.job-progress");
      say(statusNode, "sending…");
      fetch(form.dataset.script, {method: "POST", credentials: "same-origin",
                                  headers: {"Content-Type": "application/json", "Accept": "application/json",
                                            "X-CSRF-Token": form.dataset.csrf},
                                  body: JSON.stringify(formBody(form))}).then(function (r) {
        return r.json().catch(function () { return {detail: r.statusText}; }).then(function (b) {
          return {ok: r.ok, status: r.status, body: b};
        });
      }).then(function (res) {
        if (!res.ok) { say(statusNode, "Refused (" + res.status + "): " + (res.body.detail || "error"), "error"); return; }
        if (res.body.status_url) { follow(res.body.status_url, statusNode, bar); return; }
        say(statusNode, "done");
        if (res.body.url) { window.location.assign(res.body.url); }
      }).catch(function () { say(statusNode, "The request failed (network).", "error"); });
    });
  }
  // A sensor preset fills its pulses per revolution and shaft (the presets come from the page).
  function presets() {
    var node = document.getElementById("sensor-presets");
    if (!node) { return; }
    var table = JSON.parse(node.textContent);
    Array.prototype.forEach.call(document.querySelectorAll("select[data-preset]"), function (sel) {
      var fill = function () {
        var p = table[sel.value], box = sel.closest("fieldset");
        if (!p || !box) { return; }
        Array.prototype.forEach.call(box.querySelectorAll("[data-fill]"), function (el) {
          if (el.dataset.fill in p) { el.value = String(p[el.dataset.fill]); }
        });
      };
      sel.addEventListener("change", fill);
      fill();
    });
  }

  function upload(form) {
    form.addEventListener("submit", function (ev) {
      ev.preventDefault();
      var status = document.getElementById("upload-status");
      var bar = document.getElementById("upload-progress");
      var xhr = new XMLHttpRequest();
      xhr.open("POST", form.dataset.action);
      xhr.setRequestHeader("X-CSRF-Token", form.dataset.csrf);
      xhr.upload.onprogress = function (e) {
        if (e.lengthComputable) { bar.value = Math.round(100 * e.loaded / e.total); }
      };
      xhr.onload = function () {
        var body = {};
        try { body = JSON.parse(xhr.responseText); } catch (e) { body = {detail: xhr.statusText}; }
        if (xhr.status === 200 || xhr.status === 201) {
          bar.value = 100;
          status.textContent = "diagnosed — opening the report";
          window.location.assign(body.url);
        } else {
          status.textContent = "refused (" + xhr.status + "): " + (body.detail || xhr.statusText);
          status.className = "error";
        }
      };
      xhr.onerror = function () { status.textContent = "the upload failed (network)"; status.className = "error"; };
      status.textContent = "uploading…";
      status.className = "";
      xhr.send(new FormData(form));
    });
  }

  function start() {
    drawAll();
    selectors();
    presets();
    var form = document.getElementById("upload");
    if (form) { upload(form); }
    Array.prototype.forEach.call(document.querySelectorAll("form[data-script]"), scriptForm);
    Array.prototype.forEach.call(document.querySelectorAll("[data-job]"), function (node) {
      if (node.dataset.done !== "1") { follow("/ui/jobs/" + node.dataset.job, node, node.parentNode.querySelector("progress.job-progress")); }
    });
  }
  if (document.readyState === "loading") { document.addEventListener("DOMContentLoaded", start); } else { start(); }
}());
