/* iasmon pages: draws every <div class="plot" data-plot=...> with uPlot from the page's inline JSON,
 * and sends the browser upload with a progress bar. No network beyond the service itself. */
(function () {
  "use strict";
  // the verdict list comes from the page (rendered from diagnostics.verdicts), never copied here
  var verdictNode = document.getElementById("iasmon-verdicts");
  var VERDICTS = verdictNode ? JSON.parse(verdictNode.textContent) : [];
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

  function spectrum(el, d) {
    var comps = d.components.slice().sort(function (a, b) { return a.order - b.order; });
    var table = uPlot.join([
      [d.spectrum.orders, d.spectrum.amps_deg_s.map(pos)],
      [comps.map(function (c) { return c.order; }),
       comps.map(function (c) { return pos(c.value_deg_s); }),
       comps.map(function (c) { return c.band ? pos(c.band.min) : null; }),
       comps.map(function (c) { return c.band ? pos(c.band.max) : null; }),
       comps.map(function (c) { return pos(c.threshold); })]
    ]);
    var drawBands = function (u) {
      var ctx = u.ctx;
      ctx.save();
      ctx.lineWidth = 3 * devicePixelRatio;
      ctx.font = (10 * devicePixelRatio) + "px sans-serif";
      ctx.textAlign = "center";
      comps.forEach(function (c) {
        var x = u.valToPos(c.order, "x", true);
        if (x < u.bbox.left || x > u.bbox.left + u.bbox.width) { return; }
        if (c.band && pos(c.band.min) && pos(c.band.max)) {
          ctx.strokeStyle = c.exceeded ? "rgba(198,40,40,0.55)" : "rgba(46,125,50,0.45)";
          ctx.beginPath();
          ctx.moveTo(x, u.valToPos(c.band.min, "y", true));
          ctx.lineTo(x, u.valToPos(c.band.max, "y", true));
          ctx.stroke();
        }
        ctx.fillStyle = "#333";
        ctx.fillText(c.label, x, u.bbox.top + 10 * devicePixelRatio);
      });
      ctx.restore();
    };
    return new uPlot({
      width: width(el), height: 360, title: "Order spectrum",
      scales: {x: {time: false}, y: {distr: 3}},
      axes: [{label: "crankshaft order"},
             {label: "amplitude, °/s", size: 60,
              values: function (u, ticks) { return ticks.map(function (v) { return v == null ? "" : String(+v.toPrecision(2)); }); }}],
      series: [{label: "order", value: function (u, v) { return v == null ? "–" : v.toFixed(3); }},
               {label: "IAS amplitude", stroke: "#1565c0", width: 1, spanGaps: true},
               pointsOnly("component", "#000", 6),
               pointsOnly("band min", "#2e7d32", 5, "#fff"),
               pointsOnly("band max", "#2e7d32", 5),
               pointsOnly("threshold", "#c62828", 8, "#fff")],
      hooks: {draw: [drawBands]}
    }, table, el);
  }

  function waveform(el, d) {
    var w = d.waveform;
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

  function timeline(el, d) {
    var tr = d[el.dataset.key];
    var series = [{label: "recorded"}];
    var cols = [tr.t];
    VERDICTS.forEach(function (v, i) {
      cols.push(tr.verdict.map(function (x) { return x === v ? i : null; }));
      series.push(pointsOnly(v, COLOURS[v] || "#455a64", 8));
    });
    return new uPlot({
      width: width(el), height: 200, title: "Verdicts (UTC)", tzDate: utc,
      scales: {y: {range: [-0.5, VERDICTS.length - 0.5]}},
      axes: [{}, {values: function (u, ticks) { return ticks.map(function (t) { return VERDICTS[t] || ""; }); },
                  splits: function () { return VERDICTS.map(function (v, i) { return i; }); }, size: 120}],
      series: series
    }, cols, el);
  }

  function trend(el, d) {
    var tr = d[el.dataset.key];
    return new uPlot({
      width: width(el), height: 260, title: el.dataset.key + " [" + tr.unit + "] (UTC)", tzDate: utc,
      axes: [{}, {label: tr.unit, size: 60, values: fmtTicks}],
      bands: [{series: [2, 1], fill: "rgba(46,125,50,0.12)"}],
      series: [{label: "recorded"},
               {label: "band min", stroke: "#2e7d32", width: 1},
               {label: "band max", stroke: "#2e7d32", width: 1},
               {label: "threshold", stroke: "#c62828", width: 1, dash: [6, 4]},
               {label: el.dataset.key, stroke: "#1565c0", width: 1.5, points: {show: true, size: 5}}]
    }, [tr.t, tr.band_min, tr.band_max, tr.threshold, tr.value], el);
  }

  function baseline(el, d) {
    var b = d[el.dataset.key];
    return new uPlot({
      width: Math.min(width(el), 440), height: 220,
      scales: {x: {time: false, range: function (u, lo, hi) { return [lo - 2, hi + 2]; }}},
      axes: [{label: "crank speed, Hz"}, {label: b.unit, size: 60, values: fmtTicks}],
      bands: [{series: [3, 1], fill: "rgba(46,125,50,0.12)"}],
      series: [{label: "Hz"},
               {label: "min", stroke: "#2e7d32", points: {show: true, size: 8, fill: "#2e7d32"}},
               {label: "mean", stroke: "#1565c0", dash: [4, 3], points: {show: true, size: 6, fill: "#1565c0"}},
               {label: "max", stroke: "#2e7d32", points: {show: true, size: 8, fill: "#2e7d32"}}]
    }, [b.speed_hz, b.min, b.mean, b.max], el);
  }

  var MAP_LABELS = ["0.5x", "1x", "1.5x", "2x", "1fd", "2fd", "5fd"];
  var MAP_COLOURS = ["#1565c0", "#c62828", "#2e7d32", "#6a1b9a", "#ef6c00", "#00838f", "#5d4037"];

  function ordermap(el, d) {
    var m = d.order_map;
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
               ordermap: ordermap};

  function drawAll() {
    var cache = {};
    Array.prototype.forEach.call(document.querySelectorAll("div.plot[data-plot]"), function (el) {
      var src = el.dataset.source;
      if (!(src in cache)) { cache[src] = data(el); }
      var u = KINDS[el.dataset.plot](el, cache[src]);
      el.dataset.series = String(u.series.length - 1);
      el.dataset.points = String(u.data[0].length);
      window.iasmonPlots.push({id: el.id, kind: el.dataset.plot, series: u.series.length - 1, plot: u});
    });
    document.body.dataset.plotsReady = "1";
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
    var form = document.getElementById("upload");
    if (form) { upload(form); }
  }
  if (document.readyState === "loading") { document.addEventListener("DOMContentLoaded", start); } else { start(); }
}());
