// vkclouds preview: the exports of vkclouds (cube maps, panoramas, baked glTF, noise volumes) in
// three.js, loaded as a three.js user would load them. Where three.js's own loader cannot take a
// file as it is (an uncompressed KTX2 cube map: KTX2Loader gives its first face as a 2D texture),
// this page reads it itself and says which file to give three.js instead (vkclouds/preview.py
// writes the notes). ?capture=[...] renders the listed views and puts their pixels in
// #vkclouds-result (the tests read them back).
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { KTX2Loader } from 'three/addons/loaders/KTX2Loader.js';
import { HDRLoader } from 'three/addons/loaders/HDRLoader.js';
import { EXRLoader } from 'three/addons/loaders/EXRLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const FILES = window.VKCLOUDS_FILES;
const params = new URLSearchParams(location.search);
const capture = params.get('capture') ? JSON.parse(params.get('capture')) : null;
const size = capture ? [256, 256] : null;

const view = document.getElementById('view');
const renderer = new THREE.WebGLRenderer({ antialias: !capture, preserveDrawingBuffer: !!capture });
renderer.setPixelRatio(capture ? 1 : window.devicePixelRatio);
view.appendChild(renderer.domElement);
const camera = new THREE.PerspectiveCamera(60, 1, 0.05, 1e5);
const scene = new THREE.Scene();
const clock = new THREE.Clock();
let current = null;   // {file, mixer, root, volume}
const cache = new Map();
const orbit = new OrbitControls(camera, renderer.domElement);  // a model's view: drag to turn round it
orbit.enabled = false;

function resize() {
  const [w, h] = size || [view.clientWidth, view.clientHeight];
  renderer.setSize(w, h, !capture);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
}

// ---------------------------------------------------------------- KTX2 cube maps, read here
const VK_R8G8B8A8_UNORM = 37, VK_R8G8B8A8_SRGB = 43, VK_R16G16B16A16_SFLOAT = 97;

function ktx2Header(buf) {
  const dv = new DataView(buf);
  const u32 = (o) => dv.getUint32(o, true);
  return {
    vkFormat: u32(12), width: u32(20), height: u32(24), depth: u32(28), layers: u32(32), faces: u32(36),
    levels: Math.max(1, u32(40)), supercompression: u32(44),
    level0: [Number(dv.getBigUint64(80, true)), Number(dv.getBigUint64(88, true))],
  };
}

// An uncompressed KTX2 cube map (the faces +X -X +Y -Y +Z -Z one after another in level 0) as a
// CubeTexture of six DataTextures, as three.js's HDR cube loaders build one.
function ktx2Cube(buf) {
  const h = ktx2Header(buf);
  const half = h.vkFormat === VK_R16G16B16A16_SFLOAT;
  if (h.faces !== 6 || h.supercompression !== 0 || ![VK_R8G8B8A8_UNORM, VK_R8G8B8A8_SRGB, VK_R16G16B16A16_SFLOAT].includes(h.vkFormat)) return null;
  const [offset, length] = h.level0;
  const faceBytes = length / 6;
  const images = [];
  for (let f = 0; f < 6; f++) {
    const data = half ? new Uint16Array(buf, offset + f * faceBytes, faceBytes / 2) : new Uint8Array(buf, offset + f * faceBytes, faceBytes);
    const t = new THREE.DataTexture(data, h.width, h.height, THREE.RGBAFormat, half ? THREE.HalfFloatType : THREE.UnsignedByteType);
    t.needsUpdate = true;
    images.push(t);
  }
  const cube = new THREE.CubeTexture(images);
  cube.type = half ? THREE.HalfFloatType : THREE.UnsignedByteType;
  cube.format = THREE.RGBAFormat;
  cube.colorSpace = h.vkFormat === VK_R8G8B8A8_SRGB ? THREE.SRGBColorSpace : THREE.LinearSRGBColorSpace;
  cube.generateMipmaps = false;
  cube.minFilter = cube.magFilter = THREE.LinearFilter;
  cube.needsUpdate = true;
  return cube;
}

// ---------------------------------------------------------------- loading
async function load(file) {
  if (cache.has(file.url)) return cache.get(file.url);
  let item;
  if (file.kind === 'panorama') {
    const ext = file.name.toLowerCase().split('.').pop();
    const loader = ext === 'hdr' ? new HDRLoader() : ext === 'exr' ? new EXRLoader() : new THREE.TextureLoader();
    const tex = await loader.loadAsync(file.url);
    tex.mapping = THREE.EquirectangularReflectionMapping;
    if (loader instanceof THREE.TextureLoader) tex.colorSpace = THREE.SRGBColorSpace;
    item = { sky: tex };
  } else if (file.kind === 'faces') {
    const tex = await new THREE.CubeTextureLoader().loadAsync(file.faces);
    tex.colorSpace = THREE.SRGBColorSpace;
    item = { sky: tex };
  } else if (file.kind === 'ktx2-cube' || file.kind === 'volume') {
    const buf = await (await fetch(file.url)).arrayBuffer();
    let tex = file.kind === 'ktx2-cube' ? ktx2Cube(buf) : null;
    // else three.js's KTX2Loader: a compressed cube map (a CompressedCubeTexture), a volume (a Data3DTexture)
    if (!tex) tex = await new Promise((ok, fail) => ktx2Loader().parse(buf, ok, fail));
    item = file.kind === 'volume' ? { volume: tex } : { sky: tex };
  } else if (file.kind === 'gltf') {
    const gltf = await new GLTFLoader().loadAsync(file.url);
    item = { gltf };
  }
  cache.set(file.url, item);
  return item;
}

let _ktx2 = null;
function ktx2Loader() {
  if (!_ktx2) _ktx2 = new KTX2Loader().detectSupport(renderer);
  return _ktx2;
}

async function show(index) {
  const file = FILES[index];
  document.querySelectorAll('#files button').forEach((b, i) => b.classList.toggle('on', i === index));
  document.getElementById('notes').innerHTML = (file.notes || []).map((n) => `<p class="note">${n}</p>`).join('');
  const item = await load(file);
  scene.clear();
  scene.background = null;
  current = { file, item, mixer: null };
  orbit.enabled = !!item.gltf && !capture;
  if (item.sky) {
    scene.background = item.sky;
    camera.position.set(0, 0, 0);
  } else if (item.gltf) {
    const root = item.gltf.scene;
    scene.add(root);
    scene.add(new THREE.HemisphereLight(0xffffff, 0x404050, 1.5));
    const sun = new THREE.DirectionalLight(0xffffff, 2.0);
    sun.position.set(1, 2, 1.5);
    scene.add(sun);
    scene.background = new THREE.Color(0x334455);
    const box = new THREE.Box3().setFromObject(root);
    const c = box.getCenter(new THREE.Vector3());
    const r = box.getSize(new THREE.Vector3()).length() / 2;
    camera.position.set(c.x + 0.9 * r, c.y + 0.7 * r, c.z + 1.6 * r);
    camera.lookAt(c);
    orbit.target.copy(c);
    orbit.update();
    if (item.gltf.animations.length) {
      current.mixer = new THREE.AnimationMixer(root);
      const action = current.mixer.clipAction(item.gltf.animations[0]);
      action.setLoop(THREE.LoopRepeat, Infinity).play();
    }
  } else if (item.volume) {
    const tex = item.volume;
    tex.minFilter = tex.magFilter = THREE.NearestFilter;
    tex.needsUpdate = true;
    const mat = new THREE.ShaderMaterial({
      glslVersion: THREE.GLSL3,
      uniforms: { volume: { value: tex }, z: { value: 0.5 / tex.image.depth } },
      vertexShader: 'out vec2 uv_; void main() { uv_ = uv; gl_Position = vec4(position.xy * 2.0, 0.0, 1.0); }',
      fragmentShader: 'precision highp sampler3D; uniform sampler3D volume; uniform float z; in vec2 uv_; out vec4 colour;\n' +
        'void main() { colour = vec4(texture(volume, vec3(uv_.x, 1.0 - uv_.y, z)).rrr, 1.0); }',
    });
    scene.add(new THREE.Mesh(new THREE.PlaneGeometry(1, 1), mat));
    current.slice = mat;
  }
}

// ---------------------------------------------------------------- looking around
let yaw = 0, pitch = 0, dragging = null;
renderer.domElement.addEventListener('pointerdown', (e) => { dragging = [e.clientX, e.clientY]; });
window.addEventListener('pointerup', () => { dragging = null; });
window.addEventListener('pointermove', (e) => {
  if (!dragging || !current || !current.item.sky) return;
  yaw -= (e.clientX - dragging[0]) * 0.005;
  pitch = Math.max(-1.5, Math.min(1.5, pitch - (e.clientY - dragging[1]) * 0.005));
  dragging = [e.clientX, e.clientY];
});

function lookAlong(d) {
  camera.position.set(0, 0, 0);
  camera.lookAt(new THREE.Vector3(...d));
}

function frame() {
  if (current && current.item.sky && !capture) lookAlong([Math.sin(yaw) * Math.cos(pitch) * -1, Math.sin(pitch), -Math.cos(yaw) * Math.cos(pitch)]);
  if (current && current.mixer && !capture) current.mixer.update(clock.getDelta());
  if (current && current.slice && !capture) current.slice.uniforms.z.value = (performance.now() / 8000) % 1;
  renderer.render(scene, camera);
}

// ---------------------------------------------------------------- the tests' captures
async function runCaptures() {
  const out = [];
  for (const c of capture) {
    await show(c.file);
    if (c.look) lookAlong(c.look);
    if (current.mixer && c.time !== undefined) current.mixer.setTime(c.time);
    if (current.slice && c.z !== undefined) current.slice.uniforms.z.value = c.z;
    renderer.render(scene, camera);
    out.push(renderer.domElement.toDataURL('image/png'));
  }
  return out;
}

const list = document.getElementById('files');
FILES.forEach((f, i) => {
  const b = document.createElement('button');
  b.textContent = `${f.name} (${f.kind})`;
  b.onclick = () => show(i);
  list.appendChild(b);
});
resize();
window.addEventListener('resize', resize);
const result = document.getElementById('vkclouds-result');
if (capture) {
  runCaptures().then((images) => { result.textContent = JSON.stringify({ ok: true, images, revision: THREE.REVISION }); })
    .catch((e) => { result.textContent = JSON.stringify({ ok: false, error: String(e && e.stack || e) }); });
} else {
  show(0).catch((e) => { document.getElementById('notes').innerHTML = `<p class="note">${e}</p>`; });
  renderer.setAnimationLoop(frame);
}
