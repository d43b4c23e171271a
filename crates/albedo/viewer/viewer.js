// albedo view: the page's program. three.js and its OrbitControls are
// embedded as text and loaded as modules from blob URLs, so the page needs
// nothing from the network. The state of the page is written to
// <html data-albedo="..."> ("drawn N" or "error: ...") for tests.
const root = document.documentElement;
const fail = (message) => { root.dataset.albedo = 'error: ' + message; };
window.addEventListener('error', (e) => fail(e.message));
window.addEventListener('unhandledrejection', (e) => fail(String(e.reason)));

// #bare: the cloud alone, without the panels (for screenshots).
if (location.hash.includes('bare')) {
  for (const p of document.querySelectorAll('.panel')) p.style.visibility = 'hidden';
}

const text = (id) => document.getElementById(id).textContent;
const moduleUrl = (source) => URL.createObjectURL(new Blob([source], { type: 'text/javascript' }));
const threeUrl = moduleUrl(text('albedo-three'));
const THREE = await import(threeUrl);
const { OrbitControls } = await import(
  moduleUrl(text('albedo-orbit').replaceAll("from 'three'", `from '${threeUrl}'`)));

const meta = JSON.parse(text('albedo-meta'));
const bytes = (k) => {
  const s = atob(text(`albedo-blob-${k}`));
  const b = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) b[i] = s.charCodeAt(i);
  return b.buffer;
};
const positions = new Float32Array(bytes(0));
const codes = meta.fields.map((_, k) => new Uint16Array(bytes(k + 1)));
const MISSING = 65535;
const GREY = [0x6b / 255, 0x6e / 255, 0x75 / 255];

// The value of field f at point i (NaN when missing).
const valueOf = (f, i) => {
  const c = codes[f][i];
  const m = meta.fields[f];
  return c === MISSING ? NaN : m.offset + c * m.scale;
};

// Colours pass through unchanged: the maps are already in sRGB.
THREE.ColorManagement.enabled = false;
const view = document.getElementById('view');
const renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
renderer.outputColorSpace = THREE.LinearSRGBColorSpace;
renderer.setPixelRatio(window.devicePixelRatio || 1);
renderer.setSize(window.innerWidth, window.innerHeight);
renderer.setClearColor(0x1b1d22);
view.appendChild(renderer.domElement);

const geometry = new THREE.BufferGeometry();
geometry.setAttribute('position', new THREE.BufferAttribute(positions, 3));
const colours = new Float32Array(meta.points * 3);
geometry.setAttribute('color', new THREE.BufferAttribute(colours, 3));
geometry.computeBoundingSphere();
const material = new THREE.PointsMaterial({ size: 2, sizeAttenuation: false, vertexColors: true });
const cloud = new THREE.Points(geometry, material);
const scene = new THREE.Scene();
scene.add(cloud);

// LiDAR frames are z-up. Start from the sensor's side, above and behind it.
const sphere = geometry.boundingSphere;
const camera = new THREE.PerspectiveCamera(50, window.innerWidth / window.innerHeight,
  sphere.radius / 1000, sphere.radius * 20);
camera.up.set(0, 0, 1);
const from = meta.origin ? new THREE.Vector3(...meta.origin) : new THREE.Vector3(-1, -1, 0);
const out = from.clone().sub(sphere.center).setZ(0);
if (out.lengthSq() < 1e-9) out.set(-1, -1, 0);
out.normalize().multiplyScalar(sphere.radius * 1.6).setZ(sphere.radius * 0.9);
camera.position.copy(sphere.center).add(out);
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.copy(sphere.center);
controls.screenSpacePanning = true;
controls.update();

const draw = () => renderer.render(scene, camera);
controls.addEventListener('change', draw);
window.addEventListener('resize', () => {
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
  draw();
});

const format = (v) => {
  if (!Number.isFinite(v)) return 'nan';
  if (Number.isInteger(v)) return String(v);
  const a = Math.abs(v);
  return a !== 0 && (a < 1e-3 || a >= 1e5) ? v.toExponential(3) : v.toPrecision(4);
};

// Colour every point by field f: the colour map over [lo, hi], or one
// colour per id; grey where the field has no value.
const colourBy = (f) => {
  const m = meta.fields[f];
  const map = meta.colormap, pal = meta.palette;
  for (let i = 0; i < meta.points; i++) {
    const v = valueOf(f, i);
    let rgb;
    if (!Number.isFinite(v) || (m.kind === 'ids' && v < 0)) {
      rgb = null;
    } else if (m.kind === 'ids') {
      rgb = pal[((Math.round(v) % pal.length) + pal.length) % pal.length];
    } else {
      const t = Math.min(1, Math.max(0, (v - m.lo) / (m.hi - m.lo || 1)));
      rgb = map[Math.round(t * (map.length - 1))];
    }
    const c = rgb ? rgb.map((x) => x / 255) : GREY;
    colours[3 * i] = c[0]; colours[3 * i + 1] = c[1]; colours[3 * i + 2] = c[2];
  }
  geometry.attributes.color.needsUpdate = true;
  explain(f);
  draw();
};

// The colour bar (values) or the legend (ids), and the missing count.
const explain = (f) => {
  const m = meta.fields[f];
  document.getElementById('barname').textContent = m.name;
  const ramp = document.getElementById('ramp');
  const legend = document.getElementById('legend');
  legend.innerHTML = '';
  const ends = ramp.nextElementSibling;
  if (m.kind === 'ids') {
    ramp.style.display = 'none';
    ends.style.display = 'none';
    for (const [id, count] of m.ids) {
      const rgb = id < 0 ? [0x6b, 0x6e, 0x75] : meta.palette[((id % meta.palette.length) + meta.palette.length) % meta.palette.length];
      const row = document.createElement('div');
      row.innerHTML = `<span class="swatch" style="background:rgb(${rgb.join(',')})"></span>${id} <span class="hint">(${count} points)</span>`;
      legend.appendChild(row);
    }
  } else {
    ramp.style.display = '';
    ends.style.display = '';
    const ctx = ramp.getContext('2d');
    for (let x = 0; x < ramp.width; x++) {
      const rgb = meta.colormap[Math.round((x / (ramp.width - 1)) * (meta.colormap.length - 1))];
      ctx.fillStyle = `rgb(${rgb.join(',')})`;
      ctx.fillRect(x, 0, 1, ramp.height);
    }
    document.getElementById('lo').textContent = format(m.lo);
    document.getElementById('hi').textContent = format(m.hi);
  }
  document.getElementById('missing').textContent =
    `no value (grazing, no normal, or not measured): ${m.missing} points`;
};

// Click a point: all its fields.
const raycaster = new THREE.Raycaster();
const picked = document.getElementById('picked');
let down = null;
renderer.domElement.addEventListener('pointerdown', (e) => { down = [e.clientX, e.clientY]; });
// The point under a pixel, its fields shown in the panel; false where none.
const pickAt = (clientX, clientY) => {
  const ndc = new THREE.Vector2((clientX / window.innerWidth) * 2 - 1, -(clientY / window.innerHeight) * 2 + 1);
  raycaster.setFromCamera(ndc, camera);
  const distance = camera.position.distanceTo(controls.target);
  raycaster.params.Points.threshold = distance * 0.004 * material.size;
  const hit = raycaster.intersectObject(cloud)[0];
  if (!hit) { picked.style.display = 'none'; return false; }
  const i = hit.index;
  const xyz = [0, 1, 2].map((k) => positions[3 * i + k] + meta.centre[k]);
  let rows = ['x', 'y', 'z'].map((n, k) => `<tr><td>${n}</td><td class="v">${xyz[k].toFixed(3)}</td></tr>`).join('');
  rows += meta.fields.map((m, f) => `<tr><td>${m.name}</td><td class="v">${format(valueOf(f, i))}${m.exact ? '' : ' ≈'}</td></tr>`).join('');
  picked.innerHTML = `<b>point ${i}</b><table>${rows}</table>`;
  picked.style.display = 'block';
  return true;
};
renderer.domElement.addEventListener('pointerup', (e) => {
  if (!down || Math.hypot(e.clientX - down[0], e.clientY - down[1]) > 4) return;
  pickAt(e.clientX, e.clientY);
});

document.getElementById('title').textContent = meta.title;
document.getElementById('count').textContent = `${meta.points.toLocaleString('en')} points`;
const select = document.getElementById('field');
meta.fields.forEach((m, f) => {
  const o = document.createElement('option');
  o.value = String(f);
  o.textContent = m.name;
  select.appendChild(o);
});
const first = Math.max(0, meta.fields.findIndex((m) => m.name === meta.field));
select.value = String(first);
select.addEventListener('change', () => colourBy(Number(select.value)));
document.getElementById('size').addEventListener('input', (e) => {
  material.size = Number(e.target.value);
  draw();
});
if (meta.fields.length > 0) colourBy(first); else draw();
root.dataset.albedo = `drawn ${meta.points}`;
// #pick=X,Y: a click at that pixel, for tests; the panel's text goes to
// <html data-picked>.
const pick = /pick=(\d+),(\d+)/.exec(location.hash);
if (pick) {
  root.dataset.picked = pickAt(Number(pick[1]), Number(pick[2])) ? picked.textContent : 'nothing';
}
