// cgdsl view: polls /api/state, loads /api/model.glb when the model changes, keeps the
// camera across reloads, shows echo/warnings/errors and a parameter form.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";

const canvas = document.getElementById("view");
const stats = document.getElementById("stats");
const status = { version: 0, modelVersion: 0, vertexCount: 0, triangleCount: 0,
                 error: null, ready: false };
window.cgdslViewer = status;
status.camera = () => camera.position.toArray().concat(controls.target.toArray());

let renderer;
try {
  renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
} catch (e) {
  document.getElementById("nogl").classList.remove("hidden");
  throw e;
}
renderer.setPixelRatio(window.devicePixelRatio || 1);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xf6f6f8);
const camera = new THREE.PerspectiveCamera(35, 1, 0.0001, 100);
camera.up.set(0, 1, 0);
camera.position.set(0.1, 0.08, 0.1);
const controls = new OrbitControls(camera, canvas);
controls.enableDamping = false;
scene.add(new THREE.HemisphereLight(0xffffff, 0x555a66, 0.9));
const key = new THREE.DirectionalLight(0xffffff, 1.4);
camera.add(key);
key.position.set(-0.5, 1, 1);
scene.add(camera);

let model = null;      // the loaded glTF scene (parts + overlay line nodes)
let fitted = false;
let pending = false;   // draw on demand: software WebGL must not spin every frame
function requestRender() {
  if (pending) return;
  pending = true;
  requestAnimationFrame(() => { pending = false; resize(); renderer.render(scene, camera); });
}

function layerOn(name) {
  const box = document.querySelector(`#layers input[data-layer="${name}"]`);
  return box ? box.checked : true;
}

function applyLayers() {
  if (!model) return;
  model.traverse((o) => {
    const kind = o.userData && o.userData.overlay;
    if (kind) o.visible = layerOn(kind);
  });
  requestRender();
}
document.querySelectorAll("#layers input").forEach((b) => b.addEventListener("change", applyLayers));

function resize() {
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== Math.floor(w * renderer.getPixelRatio()) ||
      canvas.height !== Math.floor(h * renderer.getPixelRatio())) {
    renderer.setSize(w, h, false);
    camera.aspect = w / Math.max(h, 1);
    camera.updateProjectionMatrix();
  }
}

function fit(object) {
  const box = new THREE.Box3().setFromObject(object);
  if (box.isEmpty()) return;
  const c = box.getCenter(new THREE.Vector3());
  const r = box.getSize(new THREE.Vector3()).length() / 2 || 0.01;
  const d = r / Math.sin(THREE.MathUtils.degToRad(camera.fov) / 2);
  camera.position.copy(c).add(new THREE.Vector3(1, 0.8, 1).normalize().multiplyScalar(d));
  camera.near = d / 1000; camera.far = d * 100;
  camera.updateProjectionMatrix();
  controls.target.copy(c);
  controls.update();
}

const loader = new GLTFLoader();
async function loadModel(version) {
  const started = performance.now();
  const res = await fetch(`/api/model.glb?v=${version}`, { cache: "no-store" });
  if (!res.ok) return;
  const buf = await res.arrayBuffer();
  const gltf = await loader.parseAsync(buf, "");
  if (model) {
    scene.remove(model);
    model.traverse((o) => { if (o.geometry) o.geometry.dispose(); if (o.material) o.material.dispose(); });
  }
  model = gltf.scene;
  let vertices = 0, triangles = 0;
  const meshes = [];
  model.traverse((o) => { if (o.isMesh) meshes.push(o); });
  model.traverse((o) => {  // surfaces pushed back a little: lines on them stay visible
    if (o.isMesh && o.material) {
      o.material.polygonOffset = true;
      o.material.polygonOffsetFactor = 1;
      o.material.polygonOffsetUnits = 1;
    }
  });
  for (const o of meshes) {
    const pos = o.geometry.getAttribute("position");
    vertices += pos.count;
    triangles += o.geometry.index ? o.geometry.index.count / 3 : pos.count / 3;
  }
  scene.add(model);
  if (!fitted) { fit(model); fitted = true; }
  applyLayers();
  status.frames = (status.frames || 0) + 1;
  status.loadSeconds = (performance.now() - started) / 1000;
  status.vertexCount = vertices;
  status.triangleCount = triangles;
  status.modelVersion = version;
  stats.dataset.vertices = String(vertices);
  stats.dataset.triangles = String(triangles);
  stats.dataset.modelVersion = String(version);
}

function text(id, value) { document.getElementById(id).textContent = value; }

function showState(st) {
  text("file", st.file || "cgdsl view");
  status.error = st.error || null;
  status.errorLocation = st.error_location || null;
  const eb = document.getElementById("error-box");
  eb.classList.toggle("hidden", !st.error);
  text("error", st.error || "");
  const wb = document.getElementById("warnings-box");
  wb.classList.toggle("hidden", !(st.warnings && st.warnings.length));
  const wdiv = document.getElementById("warnings");
  wdiv.replaceChildren(...(st.warnings || []).map((w) => {
    const p = document.createElement("pre"); p.textContent = w; return p; }));
  text("echo", (st.echoes || []).join("\n"));
  const s = st.stats || {};
  stats.textContent = `${s.parts ?? 0} part(s), ${s.triangles ?? 0} triangles, ` +
    `built in ${st.seconds ?? "?"} s` + (st.ok ? "" : " — showing the last good model");
  stats.dataset.version = String(st.version);
  buildForm(st.params || [], st.overrides || {});
}

let formKey = "";
function buildForm(params, overrides) {
  const form = document.getElementById("params");
  const key = JSON.stringify(params.map((p) => [p.name, p.type, p.value]));
  if (key === formKey || form.contains(document.activeElement)) return;
  formKey = key;
  form.replaceChildren();
  for (const p of params) {
    const label = document.createElement("label");
    const span = document.createElement("span");
    span.textContent = p.name;
    const input = document.createElement("input");
    input.name = p.name;
    input.dataset.type = p.type;
    if (p.type === "bool") { input.type = "checkbox"; input.checked = !!p.value; }
    else if (p.type === "number") { input.type = "number"; input.step = "any"; input.value = p.value; }
    else { input.type = "text"; input.value = p.type === "string" ? p.value : JSON.stringify(p.value); }
    input.addEventListener("change", () => sendParam(input));
    label.append(span, input);
    form.append(label);
  }
}

async function sendParam(input) {
  let value;
  if (input.dataset.type === "bool") value = input.checked;
  else if (input.dataset.type === "number") value = Number(input.value);
  else if (input.dataset.type === "string") value = input.value;
  else { try { value = JSON.parse(input.value); } catch { value = input.value; } }
  formKey = "";
  await fetch("/api/params", { method: "POST", headers: { "Content-Type": "application/json" },
                               body: JSON.stringify({ [input.name]: value }) });
}
document.getElementById("params").addEventListener("submit", (e) => e.preventDefault());

let busy = false;
async function poll() {
  if (busy) return;
  busy = true;
  try {
    const res = await fetch("/api/state", { cache: "no-store" });
    const st = await res.json();
    if (st.version !== status.version) {
      status.version = st.version;
      showState(st);
      if (st.model_version && st.model_version !== status.modelVersion) {
        await loadModel(st.model_version);
      }
      status.ready = true;
    }
  } catch (e) {
    stats.textContent = "lost the connection to cgdsl view";
  } finally {
    busy = false;
  }
}
setInterval(poll, 250);
poll();

controls.addEventListener("change", requestRender);
window.addEventListener("resize", requestRender);
new ResizeObserver(requestRender).observe(canvas);
requestRender();
