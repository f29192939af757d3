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
    if (gl) { gl.place(name); $("ee-drawn").dataset.camera = name; }
  }

  // The same scene in WebGL (three.js, inlined): the URDF's visuals on their links, lit and
  // depth-tested, with an orthographic camera that the fixed views place exactly where the
  // SVG projection puts them (screen axes `right`, `up`; view box centred) and that the
  // mouse orbits, pans and zooms (OrbitControls). Without WebGL the SVG stays.
  const gl = data.kind === "scene" ? makeGL() : null;
  function webglWorks() {
    try {
      const c = document.createElement("canvas");
      return !!(window.WebGLRenderingContext && (c.getContext("webgl2") || c.getContext("webgl")));
    } catch (e) { return false; }
  }
  function makeGL() {
    if (typeof THREE === "undefined" || !webglWorks()) {
      $("webgl-note").hidden = false;
      return null;
    }
    const W = 640, H = 480;
    const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    renderer.setPixelRatio(1);
    renderer.setSize(W, H);
    renderer.setClearColor(0xfcfcff, 1);
    const host = $("view3d");
    host.appendChild(renderer.domElement);
    host.hidden = false;
    $("robot").style.display = "none";
    const scene = new THREE.Scene();
    const camera = new THREE.OrthographicCamera(-1, 1, 1, -1, 0.001, 1000);
    const headlight = new THREE.DirectionalLight(0xffffff, 0.75);
    headlight.position.set(0.3, 0.5, 1);
    camera.add(headlight);
    scene.add(camera);
    scene.add(new THREE.AmbientLight(0xffffff, 0.45));
    const m4 = (R, t) => new THREE.Matrix4().set(R[0], R[1], R[2], t[0], R[3], R[4], R[5], t[1], R[6], R[7], R[8], t[2], 0, 0, 0, 1);
    const material = (c, extra) => new THREE.MeshPhongMaterial(Object.assign({
      color: new THREE.Color(c[0], c[1], c[2]), opacity: c[3], transparent: c[3] < 1,
      flatShading: true, side: THREE.DoubleSide, shininess: 20 }, extra || {}));
    const b64 = (s) => Uint8Array.from(atob(s), (ch) => ch.charCodeAt(0)).buffer;
    // The links with visuals: one group each, its matrix the link's world placement.
    const V = data.visuals || { links: [], items: [] };
    const links = V.links.map(() => {
      const g = new THREE.Group();
      g.matrixAutoUpdate = false;
      scene.add(g);
      return g;
    });
    for (const it of V.items) {
      let geo;
      if (it.kind === "box") geo = new THREE.BoxGeometry(it.size[0], it.size[1], it.size[2]);
      else if (it.kind === "sphere") geo = new THREE.SphereGeometry(it.radius, 24, 16);
      else if (it.kind === "cylinder") geo = new THREE.CylinderGeometry(it.radius, it.radius, it.length, 32).rotateX(Math.PI / 2);
      else {
        geo = new THREE.BufferGeometry();
        geo.setAttribute("position", new THREE.BufferAttribute(new Float32Array(b64(it.pos)), 3));
        geo.setIndex(new THREE.BufferAttribute(it.wide ? new Uint32Array(b64(it.idx)) : new Uint16Array(b64(it.idx)), 1));
      }
      const mesh = new THREE.Mesh(geo, material(it.color));
      mesh.matrixAutoUpdate = false;
      mesh.matrix.copy(m4(it.R, it.t));
      links[it.link].add(mesh);
    }
    // The root body's box, translucent, as in the SVG.
    const h = data.half_extents;
    const body = new THREE.Group();
    body.matrixAutoUpdate = false;
    const boxGeo = new THREE.BoxGeometry(2 * h[0], 2 * h[1], 2 * h[2]);
    body.add(new THREE.Mesh(boxGeo, material([0.79, 0.83, 0.88, 0.35], { depthWrite: false })));
    body.add(new THREE.LineSegments(new THREE.EdgesGeometry(boxGeo), new THREE.LineBasicMaterial({ color: 0x334455 })));
    scene.add(body);
    // The stick figure: links between joint origins, joints, end-effector frames.
    const lineGeo = (n) => { const g = new THREE.BufferGeometry(); g.setAttribute("position", new THREE.BufferAttribute(new Float32Array(3 * n), 3)); return g; };
    const sticks = new THREE.LineSegments(lineGeo(2 * C.segments), new THREE.LineBasicMaterial({ color: 0x333333 }));
    scene.add(sticks);
    const marker = (r, color, onTop) => {
      const m = new THREE.Mesh(new THREE.SphereGeometry(r, 16, 12), new THREE.MeshBasicMaterial({ color, depthTest: !onTop }));
      if (onTop) m.renderOrder = 10;
      scene.add(m);
      return m;
    };
    const joints = Array.from({ length: C.joints }, () => marker(0.6 * data.r_joint, 0x555555, false));
    const frames = Array.from({ length: C.frames }, () => marker(data.r_frame, 0xdd0000, true));
    const path = (color, opacity) => {
      const l = new THREE.Line(lineGeo(rows.length), new THREE.LineBasicMaterial({ color, transparent: opacity < 1, opacity }));
      scene.add(l);
      return l;
    };
    const desired = Array.from({ length: C.tracked }, () => path(0x00aa00, 0.6));
    const actual = Array.from({ length: C.tracked }, () => path(0xdd0000, 1));
    for (let k = 0; k < C.tracked; k++) {
      const a = desired[k].geometry.attributes.position, b = actual[k].geometry.attributes.position;
      rows.forEach((q, i) => { a.setXYZ(i, ...v3(q, L.desired + 3 * k)); b.setXYZ(i, ...v3(q, L.tracked + 3 * k)); });
      a.needsUpdate = b.needsUpdate = true;
    }
    const flames = Array.from({ length: C.thrusters }, () => {
      const m = new THREE.Mesh(new THREE.ConeGeometry(1, 1, 16).translate(0, -0.5, 0).rotateX(Math.PI),
        new THREE.MeshBasicMaterial({ color: 0xff8800, transparent: true, opacity: 0.85 }));
      scene.add(m);
      return m;
    });
    const arrow = new THREE.ArrowHelper(new THREE.Vector3(1, 0, 0), new THREE.Vector3(), 1, 0x8800ff);
    scene.add(arrow);
    const controls = new THREE.OrbitControls(camera, renderer.domElement);
    controls.enableDamping = false;
    const Y = new THREE.Vector3(0, 1, 0);

    // A fixed view: the camera on the view's axis, its frustum the view box (its aspect
    // widened to the canvas's), so that world point p is drawn at pixel
    // ((right·p − cx) / 2hw + 1/2) W, (1/2 − (up·p − cy) / 2hh) H.
    let extent = 1;
    function place(name) {
      const v = data.views[name], b = v.box;
      const r = new THREE.Vector3(...v.right), u = new THREE.Vector3(...v.up), n = new THREE.Vector3().crossVectors(r, u);
      const cx = b[0] + b[2] / 2, cy = b[1] + b[3] / 2;
      let hw = b[2] / 2, hh = b[3] / 2;
      if (hw / hh > W / H) hh = hw * H / W; else hw = hh * W / H;
      extent = Math.max(hw, hh) * 20;
      const c0 = v3(rows[0], L.center), depth = n.dot(new THREE.Vector3(...c0));
      const target = r.clone().multiplyScalar(cx).add(u.clone().multiplyScalar(cy)).add(n.clone().multiplyScalar(depth));
      camera.left = -hw; camera.right = hw; camera.top = hh; camera.bottom = -hh;
      camera.near = 0.001; camera.far = 2 * extent; camera.zoom = 1;
      camera.up.copy(u);
      camera.position.copy(target).add(n.multiplyScalar(extent));
      camera.lookAt(target);
      camera.updateProjectionMatrix();
      controls.target.copy(target);
      controls.update();
    }
    function draw(i) {
      const r = rows[i];
      links.forEach((g, k) => { const o = L.links + 12 * k; g.matrix.copy(m4(r.slice(o, o + 9), r.slice(o + 9, o + 12))); g.matrixWorldNeedsUpdate = true; });
      const R = r.slice(L.rotation, L.rotation + 9);
      body.matrix.copy(m4(R, v3(r, L.center)));
      body.matrixWorldNeedsUpdate = true;
      const sp = sticks.geometry.attributes.position;
      for (let k = 0; k < 2 * C.segments; k++) sp.setXYZ(k, ...v3(r, L.segments + 3 * k));
      sp.needsUpdate = true;
      sticks.geometry.computeBoundingSphere();
      joints.forEach((m, k) => m.position.set(...v3(r, L.joints + 3 * k)));
      frames.forEach((m, k) => m.position.set(...v3(r, L.frames + 3 * k)));
      actual.forEach((l) => l.geometry.setDrawRange(0, i + 1));
      flames.forEach((m, k) => {
        const at = v3(r, L.thrusters + 6 * k), dir = new THREE.Vector3(...v3(r, L.thrusters + 6 * k + 3));
        const len = -r[L.thrust + k] * data.flame_m_per_n;
        m.visible = Math.abs(len) > 1e-9 && isFinite(len);
        if (!m.visible) return;
        m.position.set(...at);
        m.quaternion.setFromUnitVectors(Y, dir.multiplyScalar(Math.sign(len)).normalize());
        m.scale.set(data.flame_width, Math.abs(len), data.flame_width);
      });
      const at = new THREE.Vector3(...v3(r, L.force_at)), F = new THREE.Vector3(...v3(r, L.force)).multiplyScalar(data.arrow_m_per_n);
      const len = F.length();
      arrow.visible = len > 1e-9;
      if (arrow.visible) {
        arrow.position.copy(at);
        arrow.setDirection(F.clone().normalize());
        arrow.setLength(len, Math.min(0.3 * len, 0.05 * extent), Math.min(0.15 * len, 0.025 * extent));
      }
      renderer.render(scene, camera);
      // What was drawn, for tests: the first position task's frame as the camera projects
      // it, in canvas pixels, and where the canvas is on the page.
      const out = $("ee-drawn");
      if (data.tracked_frame !== null) {
        const p = frames[data.tracked_frame].position.clone().project(camera);
        out.dataset.px = ((p.x + 1) / 2 * W).toFixed(4);
        out.dataset.py = ((1 - p.y) / 2 * H).toFixed(4);
      }
      const box = renderer.domElement.getBoundingClientRect();
      out.dataset.canvas = [box.left + window.scrollX, box.top + window.scrollY, W, H].join(",");
    }
    let current = 0;
    controls.addEventListener("change", () => { out3d(); renderer.render(scene, camera); });
    function out3d() { $("ee-drawn").dataset.camera = "free"; }
    return {
      place,
      draw: (i) => { current = i; draw(i); },
      redraw: () => draw(current),
    };
  }

  const draw = data.kind === "scene" ? drawScene : drawPaper;
  function render(i) {
    draw(i);
    if (gl) gl.draw(i);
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
  // Resources the page fetched (none: everything is inline), for tests.
  $("ee-drawn").dataset.resources = performance.getEntriesByType("resource").length;
  fromHash();
})();
