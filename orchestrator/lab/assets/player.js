// The flight player and the event list of report.html (inlined by swarm-lab's report; no
// network, no library). It reads the JSON in <script id="flight-data"> and draws over the
// inline SVG views that carry data-map="sx ox sy oy" (pixel = s * metres + o).
// URL fragment: #t=0, #t=end, #t=SECONDS, #tick=N, #event=K (the K-th event of the list,
// 0-based) set the slider (and the selection) when the page opens.
(function () {
  "use strict";
  var node = document.getElementById("flight-data");
  if (!node) return;
  var D = JSON.parse(node.textContent);
  var F = D.frames, nf = F.tick.length, n = D.n;
  var NS = "http://www.w3.org/2000/svg";
  var $ = function (id) { return document.getElementById(id); };
  var frame = 0, playing = false, selected = -1, lastStamp = 0, simT = 0;
  var focus = null; // the selected event's drones (the others are dimmed)

  function el(tag, attrs, parent) {
    var e = document.createElementNS(NS, tag);
    for (var k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }
  function fmt(v, d) { return (Math.round(v * Math.pow(10, d)) / Math.pow(10, d)).toFixed(d); }
  function vec(p) { return "(" + fmt(p[0], 2) + ", " + fmt(p[1], 2) + ", " + fmt(p[2], 2) + ")"; }
  function esc(s) {
    return String(s).replace(/[&<>"']/g, function (c) {
      return { "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" }[c];
    });
  }
  function statusName(code) { return D.statusNames[code] || ("status " + code); }

  // The views: trajectories (top, side) and the time plots (a cursor).
  var views = [], cursors = [];
  document.querySelectorAll("svg[data-map]").forEach(function (svg) {
    var m = svg.getAttribute("data-map").split(" ").map(Number);
    var kind = svg.getAttribute("data-view");
    if (kind === "time") {
      var line = el("line", { "class": "cursor", y1: m[4], y2: m[5], stroke: "#1f2328",
        "stroke-width": 1.5, "stroke-dasharray": "4 3" }, svg);
      cursors.push({ m: m, line: line });
      return;
    }
    var ax = Number(svg.getAttribute("data-ax")), ay = Number(svg.getAttribute("data-ay"));
    var g = el("g", { "class": "overlay" }, svg);
    var v = {
      ax: ax, ay: ay, m: m,
      sel: el("g", {}, g), trails: el("g", {}, g), marks: el("g", {}, g), hits: el("g", {}, g),
      dots: [], trail: []
    };
    v.x = function (p) { return m[0] * p[ax] + m[1]; };
    v.y = function (p) { return m[2] * p[ay] + m[3]; };
    for (var i = 0; i < n; i++) {
      v.trail.push(el("polyline", { fill: "none", stroke: D.colors[i], "stroke-width": 3,
        "stroke-opacity": 0.85, "stroke-linecap": "round" }, v.trails));
      v.dots.push(el("g", {}, v.marks));
    }
    views.push(v);
  });

  function pos(f, i) { var p = F.pos[f]; return [p[3 * i], p[3 * i + 1], p[3 * i + 2]]; }
  function frameOfTick(tick) {
    var lo = 0, hi = nf - 1;
    while (lo < hi) { var mid = (lo + hi + 1) >> 1; if (F.tick[mid] <= tick) lo = mid; else hi = mid - 1; }
    return lo;
  }
  function frameOfTime(t) {
    var lo = 0, hi = nf - 1;
    while (lo < hi) { var mid = (lo + hi + 1) >> 1; if (F.t[mid] <= t) lo = mid; else hi = mid - 1; }
    return lo;
  }

  // One drone's marker: ● flying, ● ringed green arrived, × any other status (lost,
  // removed, crashed, …: every status the world reports).
  function marker(v, i, f) {
    var g = v.dots[i], p = pos(f, i), x = v.x(p), y = v.y(p), c = D.colors[i];
    var s = statusName(F.status[f][i]);
    while (g.firstChild) g.removeChild(g.firstChild);
    g.setAttribute("opacity", focus && !focus[i] ? 0.2 : 1);
    if (s === "flying") {
      el("circle", { cx: x, cy: y, r: 5, fill: c, stroke: "#fff", "stroke-width": 1.5 }, g);
    } else if (s === "arrived") {
      el("circle", { cx: x, cy: y, r: 5, fill: c, stroke: "#2ea043", "stroke-width": 2 }, g);
    } else {
      el("path", { d: "M" + (x - 5) + " " + (y - 5) + "L" + (x + 5) + " " + (y + 5) + "M" + (x - 5) + " " +
        (y + 5) + "L" + (x + 5) + " " + (y - 5), stroke: c, "stroke-width": 3 }, g);
    }
    var t = el("title", {}, g);
    t.textContent = "drone " + i + " · " + s + " · " + vec(p) + " m";
  }

  var TRAIL_S = 3;
  function render() {
    var t = F.t[frame];
    var from = frameOfTime(t - TRAIL_S);
    views.forEach(function (v) {
      for (var i = 0; i < n; i++) {
        var pts = [];
        for (var f = from; f <= frame; f++) { var p = pos(f, i); pts.push(fmt(v.x(p), 1) + "," + fmt(v.y(p), 1)); }
        v.trail[i].setAttribute("points", pts.join(" "));
        v.trail[i].setAttribute("stroke-opacity", focus && !focus[i] ? 0.15 : 0.85);
        marker(v, i, frame);
      }
    });
    cursors.forEach(function (c) {
      var x = c.m[0] * t + c.m[1];
      c.line.setAttribute("x1", x); c.line.setAttribute("x2", x);
    });
    $("slider").value = frame;
    $("clock").textContent = "t = " + fmt(t, 1) + " s · tick " + F.tick[frame] + " of " + F.tick[nf - 1];
  }
  function go(f) {
    if (!nf || !views.length) return;
    frame = Math.max(0, Math.min(nf - 1, f));
    simT = F.t[frame];
    render();
  }

  function play(on) {
    playing = on && nf > 1;
    $("play").textContent = playing ? "❚❚ pause" : "▶ play";
    if (playing) {
      if (frame >= nf - 1) go(0);
      lastStamp = 0;
      requestAnimationFrame(step);
    }
  }
  function step(stamp) {
    if (!playing) return;
    if (lastStamp) simT += (stamp - lastStamp) / 1000 * Number($("speed").value);
    lastStamp = stamp;
    var f = frameOfTime(simT);
    if (f !== frame) { frame = f; render(); }
    if (frame >= nf - 1) { play(false); return; }
    requestAnimationFrame(step);
  }

  // The selection: the event's drones ringed, their legs (position → every bend → goal)
  // dashed in their colours, their trajectories 2 s around the tick solid.
  function select(k) {
    selected = k;
    var e = D.events[k];
    views.forEach(function (v) { while (v.sel.firstChild) v.sel.removeChild(v.sel.firstChild); });
    var panel = $("selected");
    focus = null;
    if (!e) { panel.hidden = true; render(); renderRows(); return; }
    var tick = e[0], drones = e[5], legs = e[7];
    if (drones.length) {
      focus = {};
      drones.forEach(function (d) { focus[d] = true; });
    }
    go(frameOfTick(tick));
    var f0 = frameOfTime(e[1] - 2), f1 = frameOfTime(e[1] + 2);
    views.forEach(function (v) {
      drones.forEach(function (d) {
        if (d >= n) return;
        var pts = [];
        for (var f = f0; f <= f1; f++) { var p = pos(f, d); pts.push(v.x(p) + "," + v.y(p)); }
        el("polyline", { points: pts.join(" "), fill: "none", stroke: D.colors[d], "stroke-width": 5,
          "stroke-opacity": 0.35, "stroke-linecap": "round" }, v.sel);
      });
      (legs || []).forEach(function (l) {
        var d = l[0], path = l[2], c = D.colors[d] || "#000";
        var pts = path.map(function (p) { return v.x(p) + "," + v.y(p); }).join(" ");
        if (path.length > 1) {
          el("polyline", { points: pts, fill: "none", stroke: c, "stroke-width": 2.5,
            "stroke-dasharray": "7 4" }, v.sel);
          path.slice(1, path.length - 1).forEach(function (b) {
            el("rect", { x: v.x(b) - 4, y: v.y(b) - 4, width: 8, height: 8, fill: "#fff", stroke: c,
              "stroke-width": 2 }, v.sel);
          });
        }
        el("circle", { cx: v.x(path[0]), cy: v.y(path[0]), r: 11, fill: "none", stroke: "#d62728",
          "stroke-width": 2.5 }, v.sel);
      });
    });
    var html = "<b>" + esc(D.kinds[e[2]]) + "</b> · tick " + tick + " (t = " + fmt(e[1], 2) + " s)";
    if (drones.length) html += " · drone" + (drones.length > 1 ? "s " : " ") + drones.join(" and ");
    if (e[4]) html += " · " + esc(e[4]);
    if (legs && legs.length === 2) {
      var a = legs[0][2][0], b = legs[1][2][0];
      var dist = Math.sqrt(Math.pow(a[0] - b[0], 2) + Math.pow(a[1] - b[1], 2) + Math.pow(a[2] - b[2], 2));
      html += " · " + fmt(dist, 3) + " m apart at the tick's start";
    }
    html += "<ul>";
    (legs || []).forEach(function (l) {
      var path = l[2];
      html += "<li><span class=\"sw\" style=\"background:" + D.colors[l[0]] + "\"></span>drone " + l[0] +
        " at " + vec(path[0]) + " m";
      if (!l[1]) html += ": no command at this tick (trajectory only)";
      else {
        html += path.length > 2 ? ", legs → " + path.slice(1, path.length - 1).map(vec).join(" → ") +
          " → goal " + vec(path[path.length - 1]) : ", → goal " + vec(path[path.length - 1]);
      }
      html += "</li>";
    });
    if (!legs && drones.length) html += "<li>legs not recorded for this event: the trajectories around the tick are shown</li>";
    html += "</ul><button type=\"button\" id=\"unselect\">clear</button>";
    panel.innerHTML = html;
    panel.hidden = false;
    $("unselect").onclick = function () { select(-1); };
    renderRows();
  }

  // Clickable incidents in the views (losses, contacts, crashes, lost agents).
  var incidents = 0;
  D.events.forEach(function (e, k) {
    var legs = e[7];
    if (!e[6] || !legs || !legs.length || incidents >= 3000) return;
    incidents++;
    views.forEach(function (v) {
      var x = 0, y = 0;
      legs.forEach(function (l) { x += v.x(l[2][0]); y += v.y(l[2][0]); });
      var ring = el("circle", { cx: x / legs.length, cy: y / legs.length, r: 9, fill: "transparent",
        stroke: "transparent", "stroke-width": 6, "class": "hit" }, v.hits);
      el("title", {}, ring).textContent = D.kinds[e[2]] + " at tick " + e[0] + " (click for the legs)";
      ring.addEventListener("click", function () { select(k); });
    });
  });

  // The event list: every event, paged, filtered by kind; a row selects its event.
  var PAGE = 100, page = 0, shown = [];
  function filter() {
    var kind = $("ev-kind").value;
    shown = [];
    D.events.forEach(function (e, k) { if (kind === "" || D.kinds[e[2]] === kind) shown.push(k); });
    page = 0;
    renderRows();
  }
  function renderRows() {
    if (!$("ev-rows")) return;
    var pages = Math.max(1, Math.ceil(shown.length / PAGE));
    page = Math.max(0, Math.min(pages - 1, page));
    var rows = [];
    for (var j = page * PAGE; j < Math.min(shown.length, (page + 1) * PAGE); j++) {
      var k = shown[j], e = D.events[k];
      rows.push("<tr data-k=\"" + k + "\"" + (k === selected ? " class=\"sel\"" : "") + "><td class=\"n\">" + k +
        "</td><td class=\"n\">" + e[0] + "</td><td class=\"n\">" + fmt(e[1], 2) + "</td><td>" + esc(D.sources[e[3]]) +
        "</td><td><span style=\"color:" + D.kindColors[e[2]] + "\">◆</span> " + esc(D.kinds[e[2]]) + "</td><td>" +
        e[5].join(", ") + "</td><td>" + esc(e[4]) + "</td></tr>");
    }
    $("ev-rows").innerHTML = rows.join("");
    $("ev-page").textContent = "page " + (page + 1) + " of " + pages + " · " + shown.length + " events";
    $("ev-prev").disabled = page === 0;
    $("ev-next").disabled = page >= pages - 1;
  }
  var kinds = $("ev-kind");
  if (kinds) {
    D.kinds.forEach(function (k) { var o = document.createElement("option"); o.value = k; o.textContent = k; kinds.appendChild(o); });
    kinds.onchange = filter;
    $("ev-prev").onclick = function () { page--; renderRows(); };
    $("ev-next").onclick = function () { page++; renderRows(); };
    $("ev-rows").addEventListener("click", function (ev) {
      var tr = ev.target.closest("tr[data-k]");
      if (!tr) return;
      select(Number(tr.getAttribute("data-k")));
      var t = $("trajectories");
      if (t && t.scrollIntoView) t.scrollIntoView({ behavior: "smooth", block: "start" });
    });
    $("events-ui").hidden = false;
    filter();
  }

  function fromHash() {
    var h = {};
    location.hash.replace(/^#/, "").split("&").forEach(function (kv) {
      var p = kv.split("="); if (p[0]) h[p[0]] = decodeURIComponent(p[1] || "");
    });
    if (h.event !== undefined && D.events[Number(h.event)]) { select(Number(h.event)); return; }
    if (h.tick !== undefined) go(frameOfTick(Number(h.tick)));
    else if (h.t === "end") go(nf - 1);
    else if (h.t !== undefined) go(frameOfTime(Number(h.t) || 0));
  }

  if (nf > 0 && views.length) {
    var slider = $("slider");
    slider.max = nf - 1;
    slider.oninput = function () { play(false); go(Number(slider.value)); };
    $("play").onclick = function () { play(!playing); };
    document.addEventListener("keydown", function (ev) {
      if (ev.target.tagName === "INPUT" && ev.target.type !== "range") return;
      if (ev.key === " " && ev.target.tagName !== "BUTTON") { ev.preventDefault(); play(!playing); }
      if (ev.key === "ArrowRight") go(frame + 1);
      if (ev.key === "ArrowLeft") go(frame - 1);
    });
    $("player").hidden = false;
    go(0);
    fromHash();
    window.addEventListener("hashchange", fromHash);
  }
})();
