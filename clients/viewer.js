// viewer.html's script (bundled by esbuild into viewer.bundle.js, which pipeline/export.py
// inlines): the page's embedded .glb shown with three.js from the scene camera, orbitable,
// every material unlit, so the baked shadows show with no lights at all.
import * as THREE from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';

function bytesOf(base64) {
  const text = atob(base64);
  const bytes = new Uint8Array(text.length);
  for (let i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
  return bytes.buffer;
}

function unlit(material) {
  // The glTF's base colour, texture and vertex colours, without lighting.
  return new THREE.MeshBasicMaterial({
    name: material.name, color: material.color, map: material.map, vertexColors: material.vertexColors,
    side: material.side, transparent: material.transparent, opacity: material.opacity, alphaTest: material.alphaTest,
  });
}

const renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);
renderer.setSize(window.innerWidth, window.innerHeight);
document.body.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xffffff);
let camera = null;
let controls = null;
const render = () => renderer.render(scene, camera);

new GLTFLoader().parse(bytesOf(document.getElementById('umbra-glb').textContent.trim()), '', (gltf) => {
  scene.add(gltf.scene);
  gltf.scene.updateMatrixWorld(true);
  gltf.scene.traverse((o) => {
    if (o.isMesh) o.material = Array.isArray(o.material) ? o.material.map(unlit) : unlit(o.material);
  });
  const box = new THREE.Box3().setFromObject(gltf.scene);
  const centre = box.getCenter(new THREE.Vector3());
  const aspect = window.innerWidth / window.innerHeight;
  const source = gltf.cameras.length ? gltf.cameras[0] : null;
  if (source && source.isPerspectiveCamera) {
    camera = new THREE.PerspectiveCamera(source.fov, aspect, source.near, source.far);
  } else if (source && source.isOrthographicCamera) {
    const h = (source.top - source.bottom) / 2;
    camera = new THREE.OrthographicCamera(-h * aspect, h * aspect, h, -h, source.near, source.far);
  } else {
    camera = new THREE.PerspectiveCamera(40, aspect, 0.01, 1000);
    camera.position.copy(centre).add(new THREE.Vector3(0, -1, 0.6).multiplyScalar(box.getSize(new THREE.Vector3()).length()));
    camera.lookAt(centre);
  }
  if (source) {
    const scale = new THREE.Vector3();
    source.matrixWorld.decompose(camera.position, camera.quaternion, scale);
  }
  camera.updateMatrixWorld(true);
  // Orbit round the point ahead of the camera nearest the scene's centre.
  const forward = new THREE.Vector3(0, 0, -1).applyQuaternion(camera.quaternion);
  const ahead = Math.max(centre.clone().sub(camera.position).dot(forward), 1e-3);
  controls = new OrbitControls(camera, renderer.domElement);
  controls.target.copy(camera.position).addScaledVector(forward, ahead);
  controls.update();
  controls.addEventListener('change', render);
  window.addEventListener('resize', () => {
    renderer.setSize(window.innerWidth, window.innerHeight);
    if (camera.isPerspectiveCamera) camera.aspect = window.innerWidth / window.innerHeight;
    camera.updateProjectionMatrix();
    render();
  });
  render();
  document.title = 'Umbra viewer: ready';
}, (error) => {
  document.body.textContent = 'Could not read the scene: ' + error;
});
