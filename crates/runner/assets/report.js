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

  // The paper's robot in its plane: corners, joints and end-effector as (x, y) per row.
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

  function drawPaper(i) {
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
    $("caption").textContent = "t = " + t.toFixed(3) + " s, F = (" + F[0].toFixed(3) + ", " + F[1].toFixed(3) + ") N";
    // What was drawn, read back from the drawing, for tests.
    const out = $("ee-drawn");
    out.dataset.t = t;
    out.dataset.x = e.getAttribute("cx");
    out.dataset.y = e.getAttribute("cy");
    out.textContent = "end-effector drawn at (" + out.dataset.x + ", " + out.dataset.y + ") m";
  }

  // A URDF robot as a 3-D scene (world-frame points per row), projected orthographically
  // onto the chosen view's (right, up) axes, as crates/runner/present/scene.rs does.
  let view = data.default_view;
  const C = data.counts || {};
  const v3 = (r, k) => [r[k], r[k + 1], r[k + 2]];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  function proj(p) { const v = data.views[view]; return [dot(v.right, p), dot(v.up, p)]; }
  const FACES = [[0, 2, 6, 4], [1, 3, 7, 5], [0, 1, 5, 4], [2, 3, 7, 6], [0, 1, 3, 2], [4, 5, 7, 6]];

  function drawScene(i) {
    const r = rows[i], t = r[L.t], h = data.half_extents;
    const c = v3(r, L.center), R = [v3(r, L.rotation), v3(r, L.rotation + 3), v3(r, L.rotation + 6)];
    const corners = [0, 1, 2, 3, 4, 5, 6, 7].map((k) => {
      const b = [(k & 1 ? 1 : -1) * h[0], (k >> 1 & 1 ? 1 : -1) * h[1], (k >> 2 & 1 ? 1 : -1) * h[2]];
      return proj([0, 1, 2].map((a) => c[a] + dot(R[a], b)));
    });
    FACES.forEach((f, k) => $("face" + (k + 1)).setAttribute("points", f.map((j) => fmt(corners[j])).join(" ")));
    for (let k = 0; k < C.thrusters; k++) {
      const at = v3(r, L.thrusters + 6 * k), dir = v3(r, L.thrusters + 6 * k + 3);
      const len = -r[L.thrust + k] * data.flame_m_per_n;
      const b = proj(at), e = proj([0, 1, 2].map((a) => at[a] + dir[a] * len));
      const dx = e[0] - b[0], dy = e[1] - b[1], n = Math.hypot(dx, dy), w = data.flame_width;
      $("flame" + (k + 1)).setAttribute("points", n > 1e-9 && isFinite(n)
        ? [[b[0] - dy / n * w, b[1] + dx / n * w], e, [b[0] + dy / n * w, b[1] - dx / n * w]].map(fmt).join(" ") : "");
    }
    let d = "";
    for (let k = 0; k < C.segments; k++) {
      d += "M" + fmt(proj(v3(r, L.segments + 6 * k))) + " L" + fmt(proj(v3(r, L.segments + 6 * k + 3))) + " ";
    }
    $("links").setAttribute("d", d.trim());
    for (let k = 0; k < C.joints; k++) {
      const j = proj(v3(r, L.joints + 3 * k)), el = $("joint" + (k + 1));
      el.setAttribute("cx", j[0]); el.setAttribute("cy", j[1]);
    }
    for (let k = 0; k < C.frames; k++) {
      const p = proj(v3(r, L.frames + 3 * k)), el = $("frame" + (k + 1));
      el.setAttribute("cx", p[0]); el.setAttribute("cy", p[1]);
    }
    for (let k = 0; k < C.tracked; k++) {
      $("actual" + (k + 1)).setAttribute("points", rows.slice(0, i + 1).map((q) => fmt(proj(v3(q, L.tracked + 3 * k)))).join(" "));
    }
    const at = v3(r, L.force_at), F = v3(r, L.force);
    const tail = proj(at), head = proj([0, 1, 2].map((a) => at[a] + F[a] * data.arrow_m_per_n)), f = $("force");
    f.setAttribute("x1", tail[0]); f.setAttribute("y1", tail[1]);
    f.setAttribute("x2", head[0]); f.setAttribute("y2", head[1]);
    $("caption").textContent = "t = " + t.toFixed(3) + " s, " + view + " view, F = (" + F.map((x) => x.toFixed(3)).join(", ") + ") N";
    // What was drawn, read back from the drawing, for tests: the first position task's frame,
    // in the world frame (from the row) and on the screen (from its circle).
    const out = $("ee-drawn");
    out.dataset.t = t;
    out.dataset.view = view;
    if (data.tracked_frame !== null) {
      const p = v3(r, L.tracked), el = $("frame" + (data.tracked_frame + 1));
      [out.dataset.x, out.dataset.y, out.dataset.z] = p;
      out.dataset.u = el.getAttribute("cx");
      out.dataset.v = el.getAttribute("cy");
      out.textContent = "end-effector drawn at (" + p.join(", ") + ") m, (" + out.dataset.u + ", " + out.dataset.v + ") on the " + view + " view";
    }
  }

  // Switches the 3-D view: axes, view box, the paths that do not move.
  function setView(name) {
    if (!data.views || !data.views[name]) return;
    view = name;
    const b = data.views[name].box, svg = $("robot");
    svg.setAttribute("viewBox", b[0] + " " + (-(b[1] + b[3])) + " " + b[2] + " " + b[3]);
    svg.setAttribute("height", Math.round(Math.min(900, Math.max(200, 640 * b[3] / b[2]))));
    svg.setAttribute("aria-label", "the robot, " + name + " view");
    for (let k = 0; k < C.tracked; k++) {
      $("desired" + (k + 1)).setAttribute("points", rows.map((q) => fmt(proj(v3(q, L.desired + 3 * k)))).join(" "));
    }
    document.querySelectorAll("#views button").forEach((b) => b.classList.toggle("on", b.dataset.view === name));
  }

  const draw = data.kind === "scene" ? drawScene : drawPaper;
  function render(i) {
    draw(i);
    const t = rows[i][L.t];
    for (const p of plots) {
      const x = p.px0 + (t - p.x0) / (p.x1 - p.x0) * (p.px1 - p.px0);
      p.line.setAttribute("x1", x);
      p.line.setAttribute("x2", x);
    }
    $("time").textContent = t.toFixed(3);
  }
  document.querySelectorAll("#views button").forEach((b) => b.addEventListener("click", () => {
    setView(b.dataset.view);
    render(+slider.value);
  }));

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

  // `#t=1.25` opens the page at that time; `#t=0&play` also starts playing from there;
  // `&view=xz` chooses a 3-D page's view.
  function fromHash() {
    const m = /t=([0-9.eE+-]+)/.exec(location.hash);
    const v = /view=(\w+)/.exec(location.hash);
    setPlaying(false);
    if (data.kind === "scene") setView(v ? v[1] : view);
    slider.value = m ? rowAt(parseFloat(m[1])) : rows.length - 1;
    render(+slider.value);
    if (/(^#|&)play\b/.test(location.hash)) setPlaying(true);
  }
  window.addEventListener("hashchange", fromHash);
  $("controls").hidden = false;
  $("ee-drawn").hidden = false;
  fromHash();
})();
