// spacemanip report: animates the robot and moves a time cursor over every figure.
// The page is complete without this script; it only enhances it.
"use strict";
(function () {
  const data = JSON.parse(document.getElementById("data").textContent);
  const L = data.layout; // column offsets into each row
  const rows = data.rows;
  const $ = (id) => document.getElementById(id);
  const slider = $("slider"), play = $("play"), speed = $("speed");
  const svgNS = "http://www.w3.org/2000/svg";
  const pt = (r, k) => [r[k], r[k + 1]];
  const fmt = (p) => p[0] + "," + p[1];

  // One cursor line per figure, at the pixel x of time t (plotters' mapping, from Rust).
  const plots = Array.from(document.querySelectorAll("figure.plot")).map((fig) => {
    const d = fig.dataset, svg = fig.querySelector("svg");
    const line = document.createElementNS(svgNS, "line");
    line.setAttribute("class", "cursor");
    line.setAttribute("y1", d.py0);
    line.setAttribute("y2", d.py1);
    svg.appendChild(line);
    return { line, x0: +d.x0, x1: +d.x1, px0: +d.px0, px1: +d.px1 };
  });

  function flame(r, k) {
    const th = data.thrusters[k], c = pt(r, L.corners + 2 * th.corner);
    const c0 = pt(r, L.corners), c1 = pt(r, L.corners + 2), c3 = pt(r, L.corners + 6);
    const unit = (a, b) => { const x = a[0] - b[0], y = a[1] - b[1], n = Math.hypot(x, y); return [x / n, y / n]; };
    const ex = unit(c0, c1), ey = unit(c0, c3);
    const d = [ex[0] * th.dir[0] + ey[0] * th.dir[1], ex[1] * th.dir[0] + ey[1] * th.dir[1]];
    const len = data.flame_m_per_n * Math.max(0, r[L.thrust + k]), w = 0.012;
    const tip = [c[0] + d[0] * len, c[1] + d[1] * len];
    return [[c[0] - d[1] * w, c[1] + d[0] * w], tip, [c[0] + d[1] * w, c[1] - d[0] * w]];
  }

  function render(i) {
    const r = rows[i], t = r[L.t];
    const corners = [0, 1, 2, 3].map((k) => pt(r, L.corners + 2 * k));
    $("body").setAttribute("points", corners.map(fmt).join(" "));
    const centre = [0, 1].map((a) => corners.reduce((s, c) => s + c[a], 0) / 4);
    for (let k = 0; k < 8; k++) $("flame" + (k + 1)).setAttribute("points", flame(r, k).map(fmt).join(" "));
    const joints = [0, 1, 2].map((k) => pt(r, L.joints + 2 * k)), ee = pt(r, L.ee);
    $("links").setAttribute("points", joints.concat([ee]).map(fmt).join(" "));
    $("mount").setAttribute("points", fmt(centre) + " " + fmt(joints[0]));
    joints.forEach((j, k) => { $("joint" + (k + 1)).setAttribute("cx", j[0]); $("joint" + (k + 1)).setAttribute("cy", j[1]); });
    const e = $("ee");
    e.setAttribute("cx", ee[0]);
    e.setAttribute("cy", ee[1]);
    const f = $("force"), F = pt(r, L.force);
    f.setAttribute("x1", ee[0]); f.setAttribute("y1", ee[1]);
    f.setAttribute("x2", ee[0] + data.arrow_m_per_n * F[0]); f.setAttribute("y2", ee[1] + data.arrow_m_per_n * F[1]);
    $("actual").setAttribute("points", rows.slice(0, i + 1).map((q) => fmt(pt(q, L.ee))).join(" "));
    for (const p of plots) {
      const x = p.px0 + (t - p.x0) / (p.x1 - p.x0) * (p.px1 - p.px0);
      p.line.setAttribute("x1", x);
      p.line.setAttribute("x2", x);
    }
    $("time").textContent = t.toFixed(3);
    $("caption").textContent = "t = " + t.toFixed(3) + " s, F = (" + F[0].toFixed(3) + ", " + F[1].toFixed(3) + ") N";
    // What was drawn, read back from the drawing, for tests.
    const out = $("ee-drawn");
    out.dataset.t = t;
    out.dataset.x = e.getAttribute("cx");
    out.dataset.y = e.getAttribute("cy");
    out.textContent = "end-effector drawn at (" + out.dataset.x + ", " + out.dataset.y + ") m";
  }

  // The row nearest to time t (rows are sorted by t).
  function rowAt(t) {
    let lo = 0, hi = rows.length - 1;
    while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (rows[mid][L.t] <= t) lo = mid; else hi = mid; }
    return Math.abs(rows[hi][L.t] - t) < Math.abs(rows[lo][L.t] - t) ? hi : lo;
  }

  let playing = false, simT = 0, last = null;
  function frame(now) {
    if (!playing) return;
    if (last !== null) simT += (now - last) / 1000 * +speed.value;
    last = now;
    const end = rows[rows.length - 1][L.t];
    if (simT >= end) { simT = end; setPlaying(false); }
    slider.value = rowAt(simT);
    render(+slider.value);
    if (playing) requestAnimationFrame(frame);
  }
  function setPlaying(on) {
    playing = on;
    play.textContent = on ? "Pause" : "Play";
    if (on) {
      if (+slider.value >= rows.length - 1) slider.value = 0;
      simT = rows[+slider.value][L.t];
      last = null;
      requestAnimationFrame(frame);
    }
  }
  play.addEventListener("click", () => setPlaying(!playing));
  slider.addEventListener("input", () => { setPlaying(false); render(+slider.value); });

  // `#t=1.25` opens the page at that time; `#t=0&play` also starts playing from there.
  function fromHash() {
    const m = /t=([0-9.eE+-]+)/.exec(location.hash);
    setPlaying(false);
    slider.value = m ? rowAt(parseFloat(m[1])) : rows.length - 1;
    render(+slider.value);
    if (/(^#|&)play\b/.test(location.hash)) setPlaying(true);
  }
  window.addEventListener("hashchange", fromHash);
  $("controls").hidden = false;
  $("ee-drawn").hidden = false;
  fromHash();
})();
