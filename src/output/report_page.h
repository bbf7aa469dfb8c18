// The HTML/JS template of `posegen report`, kept apart from the C++ that fills it.
#pragma once
namespace posegen::report_page {

inline constexpr const char* kHead = R"html(<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>posegen report</title>
<style>
body { font-family: sans-serif; margin: 0; display: flex; height: 100vh; }
#side { width: 300px; overflow-y: auto; border-right: 1px solid #ccc; padding: 8px; box-sizing: border-box; }
#main { flex: 1; display: flex; flex-direction: column; }
#view { flex: 1; position: relative; min-height: 300px; }
#view canvas { display: block; width: 100%; height: 100%; }
#controls { padding: 6px; border-top: 1px solid #ccc; display: flex; gap: 8px; align-items: center; }
.card { padding: 4px 6px; margin: 2px 0; border: 1px solid #ddd; cursor: pointer; border-radius: 4px; }
.card.selected { background: #e4ecff; border-color: #6a8df0; }
table { border-collapse: collapse; font-size: 13px; }
td, th { border: 1px solid #ccc; padding: 2px 6px; }
h3 { margin: 10px 0 4px; }
</style></head><body>
<div id="side"><h3>Motions</h3><div id="gallery"></div><div id="metrics"></div><div id="losses"></div></div>
<div id="main"><div id="view"></div>
<div id="controls">
<button id="play">play</button>
<input id="scrub" type="range" min="0" value="0" style="flex: 1">
<span id="frame-counter">frame 1</span>
<label>speed <select id="speed"><option>0.25</option><option>0.5</option><option selected>1</option><option>2</option></select></label>
<span id="title"></span>
</div></div>
)html";

// Everything below runs after `window.POSEGEN` (the data) and `THREE` are defined.
inline constexpr const char* kApp = R"js(
(function () {
  const D = window.POSEGEN;
  const raw = Uint8Array.from(atob(D.joints), (c) => c.charCodeAt(0));
  const joints = new Int16Array(raw.buffer);  // (N, T, J, 3) in units of D.scale metres
  const N = D.count, T = D.frames, J = D.skeleton.joints.length;
  const state = { sequence: 0, frame: 0, playing: false, speed: 1 };
  window.posegenState = state;

  const view = document.getElementById('view');
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  view.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xffffff);
  const up = new THREE.Vector3(D.up[0], D.up[1], D.up[2]);
  const camera = new THREE.PerspectiveCamera(40, 1, 0.01, 100);
  camera.up.copy(up);

  // Ground: a grid of half-metre squares in the plane normal to the data's up axis, at the lowest
  // joint, under the shown sequence and just larger than its path (placed by frameSequence).
  let grid = null;

  const sideColour = { left: [0.12, 0.38, 0.85], right: [0.86, 0.22, 0.16], centre: [0.22, 0.22, 0.22] };
  const bones = [];
  D.skeleton.chains.forEach((chain, c) => {
    for (let i = 1; i < chain.length; ++i) bones.push([chain[i - 1], chain[i], D.skeleton.chain_sides[c] || 'centre']);
  });
  const positions = new Float32Array(bones.length * 6);
  const colours = new Float32Array(bones.length * 6);
  bones.forEach((b, i) => { colours.set(sideColour[b[2]], i * 6); colours.set(sideColour[b[2]], i * 6 + 3); });
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.BufferAttribute(positions, 3));
  geometry.setAttribute('color', new THREE.BufferAttribute(colours, 3));
  const lines = new THREE.LineSegments(geometry, new THREE.LineBasicMaterial({ vertexColors: true }));
  scene.add(lines);
  const dots = new THREE.Points(new THREE.BufferGeometry(), new THREE.PointsMaterial({ color: 0x333333, size: 0.03 }));
  const dotPositions = new Float32Array(J * 3);
  dots.geometry.setAttribute('position', new THREE.BufferAttribute(dotPositions, 3));
  scene.add(dots);

  function joint(n, t, j, k) { return joints[((n * T + t) * J + j) * 3 + k] * D.scale; }
  function pose() {
    const n = state.sequence, t = Math.min(T - 1, Math.floor(state.frame));
    bones.forEach((b, i) => {
      for (let k = 0; k < 3; ++k) { positions[i * 6 + k] = joint(n, t, b[0], k); positions[i * 6 + 3 + k] = joint(n, t, b[1], k); }
    });
    for (let j = 0; j < J; ++j) for (let k = 0; k < 3; ++k) dotPositions[j * 3 + k] = joint(n, t, j, k);
    geometry.attributes.position.needsUpdate = true;
    dots.geometry.attributes.position.needsUpdate = true;
    let action = '';
    for (const [first, name] of D.segments[n] || []) if (first <= t) action = name;
    document.getElementById('frame-counter').textContent = 'frame ' + (t + 1) + ' / ' + T + (action ? ' \u00b7 ' + action : '');
    document.getElementById('scrub').value = t;
  }

  // Orbit (left drag), pan (right or shift drag) and zoom (wheel) around a target.
  const target = new THREE.Vector3();
  const depth = new THREE.Vector3(0, 0, 0); depth.setComponent(Math.abs(D.up[2]) > 0.5 ? 1 : 2, -1);
  let azimuth = 0.5, elevation = 0.25, distance = 1;
  // The first view of a sequence: aimed at the centre of every joint over all its frames, from
  // where the sphere around them fits the narrower of the two fields of view, so the whole body
  // and its path are in sight whatever the window's shape.
  function frameSequence(n) {
    const low = [Infinity, Infinity, Infinity], high = [-Infinity, -Infinity, -Infinity];
    let lowest = Infinity;  // along up
    for (let t = 0; t < T; ++t) for (let j = 0; j < J; ++j) {
      const p = [joint(n, t, j, 0), joint(n, t, j, 1), joint(n, t, j, 2)];
      for (let k = 0; k < 3; ++k) { low[k] = Math.min(low[k], p[k]); high[k] = Math.max(high[k], p[k]); }
      lowest = Math.min(lowest, up.x * p[0] + up.y * p[1] + up.z * p[2]);
    }
    target.set((low[0] + high[0]) / 2, (low[1] + high[1]) / 2, (low[2] + high[2]) / 2);
    const radius = Math.max(0.2, Math.hypot(high[0] - low[0], high[1] - low[1], high[2] - low[2]) / 2);
    const vertical = camera.fov * Math.PI / 180;
    const horizontal = 2 * Math.atan(Math.tan(vertical / 2) * camera.aspect);
    distance = 1.05 * radius / Math.sin(Math.min(vertical, horizontal) / 2);
    if (grid) { scene.remove(grid); grid.geometry.dispose(); }
    const squares = 2 * Math.ceil((radius + 0.5) / 0.5);
    grid = new THREE.GridHelper(squares * 0.5, squares, 0xbbbbbb, 0xdddddd);
    grid.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), up);
    grid.position.copy(target).add(up.clone().multiplyScalar(lowest - target.dot(up)));
    scene.add(grid);
    placeCamera();
    // The sphere overstates a body's outline: move in until the joints span 90% of the view,
    // staying outside the sphere so that every joint stays in front of the camera.
    for (let step = 0; step < 4; ++step) {
      distance = Math.max(1.2 * radius, distance * framing() / 0.9);
      placeCamera();
    }
  }
  // The largest |x| or |y| of any joint of the shown sequence, over all its frames, in the
  // camera's normalised device coordinates (at most 1: all in view). Tests read it too.
  function framing() {
    let largest = 0;
    const point = new THREE.Vector3();
    camera.updateMatrixWorld();
    for (let t = 0; t < T; ++t) for (let j = 0; j < J; ++j) {
      point.set(joint(state.sequence, t, j, 0), joint(state.sequence, t, j, 1), joint(state.sequence, t, j, 2)).project(camera);
      largest = Math.max(largest, Math.abs(point.x), Math.abs(point.y));
    }
    return largest;
  }
  window.posegenFraming = framing;
  function placeCamera() {
    const side = new THREE.Vector3().crossVectors(up, depth);
    const horizontal = depth.clone().multiplyScalar(Math.cos(azimuth)).add(side.multiplyScalar(Math.sin(azimuth)));
    const offset = horizontal.multiplyScalar(Math.cos(elevation)).add(up.clone().multiplyScalar(Math.sin(elevation)));
    camera.position.copy(target).add(offset.multiplyScalar(distance));
    camera.lookAt(target);
  }
  let drag = null;
  renderer.domElement.addEventListener('contextmenu', (e) => e.preventDefault());
  renderer.domElement.addEventListener('pointerdown', (e) => { drag = { x: e.clientX, y: e.clientY, pan: e.button === 2 || e.shiftKey }; });
  window.addEventListener('pointerup', () => { drag = null; });
  window.addEventListener('pointermove', (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX; drag.y = e.clientY;
    if (drag.pan) {
      const right = new THREE.Vector3().setFromMatrixColumn(camera.matrix, 0);
      const camUp = new THREE.Vector3().setFromMatrixColumn(camera.matrix, 1);
      target.add(right.multiplyScalar(-dx * distance * 0.002)).add(camUp.multiplyScalar(dy * distance * 0.002));
    } else {
      azimuth -= dx * 0.01;
      elevation = Math.max(-1.4, Math.min(1.4, elevation + dy * 0.01));
    }
    placeCamera();
  });
  renderer.domElement.addEventListener('wheel', (e) => { e.preventDefault(); distance *= Math.exp(e.deltaY * 0.001); placeCamera(); }, { passive: false });

  const scrub = document.getElementById('scrub');
  scrub.max = T - 1;
  scrub.addEventListener('input', () => { state.frame = Number(scrub.value); pose(); });
  document.getElementById('play').addEventListener('click', () => {
    state.playing = !state.playing;
    document.getElementById('play').textContent = state.playing ? 'pause' : 'play';
  });
  document.getElementById('speed').addEventListener('change', (e) => { state.speed = Number(e.target.value); });

  const gallery = document.getElementById('gallery');
  function select(n) {
    state.sequence = n; state.frame = 0;
    gallery.querySelectorAll('.card').forEach((card, i) => card.classList.toggle('selected', i === n));
    document.getElementById('title').textContent = '#' + n + (D.names[n] ? ' ' + D.names[n] : '');
    frameSequence(n);
    pose();
  }
  for (let n = 0; n < N; ++n) {
    const card = document.createElement('div');
    card.className = 'card';
    card.dataset.index = n;
    card.textContent = '#' + n + (D.names[n] ? '  ' + D.names[n] : '');
    card.addEventListener('click', () => select(n));
    gallery.appendChild(card);
  }

  if (D.metrics) {
    const rows = Object.entries(D.metrics.metrics || {}).map(([k, v]) => '<tr><td>' + k + '</td><td>' + v.mean.toFixed(4) + ' &plusmn; ' + v.ci95.toFixed(4) + '</td></tr>');
    document.getElementById('metrics').innerHTML = '<h3>Metrics</h3><div>' + (D.metrics.source || '') + '</div><table><tr><th>metric</th><th>mean &plusmn; ci95</th></tr>' + rows.join('') + '</table>';
  }
  if (D.losses) {
    let html = '<h3>Training losses</h3>';
    for (const [name, values] of Object.entries(D.losses.series)) {
      const xs = D.losses.iterations, lo = Math.min(...values), hi = Math.max(...values) || 1;
      const points = values.map((v, i) => (i / Math.max(1, values.length - 1) * 260).toFixed(1) + ',' + (70 - (v - lo) / ((hi - lo) || 1) * 60).toFixed(1)).join(' ');
      html += '<div>' + name + ' (' + lo.toPrecision(3) + ' .. ' + hi.toPrecision(3) + ', to iteration ' + xs[xs.length - 1] + ')</div>' +
              '<svg width="270" height="75" class="loss-curve"><polyline fill="none" stroke="#2a5bd7" points="' + points + '"/></svg>';
    }
    document.getElementById('losses').innerHTML = html;
  }

  function resize() {
    const w = view.clientWidth, h = view.clientHeight;
    renderer.setSize(w, h, false);
    camera.aspect = w / Math.max(h, 1);
    camera.updateProjectionMatrix();
  }
  window.addEventListener('resize', resize);
  let last = performance.now();
  function tick(now) {
    const dt = (now - last) / 1000; last = now;
    if (state.playing) { state.frame = (state.frame + dt * D.fps * state.speed) % T; pose(); }
    renderer.render(scene, camera);
    requestAnimationFrame(tick);
  }
  resize(); select(0);
  requestAnimationFrame(tick);
})();
)js";

}  // namespace posegen::report_page
