// Loads a GLB with three.js's GLTFLoader (and its Meshopt decoder) in headless Chromium, the
// way a web viewer would, frames it, renders it with software WebGL and writes a screenshot.
// Usage: node scripts/gltf/render.mjs FILE.glb OUT.png   (after `npm ci` in scripts/gltf;
// Chromium from Debian's package at /usr/bin/chromium, or $CHROMIUM)
// Prints one JSON line: the triangles three.js drew (instances counted), the meshes and the
// fraction of the picture the model covers.
import { createServer } from "node:http";
import { readFileSync, writeFileSync, existsSync } from "node:fs";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

const here = dirname(fileURLToPath(import.meta.url));
const [glbPath, pngPath] = process.argv.slice(2);
if (!glbPath || !pngPath) {
  console.error("usage: node render.mjs FILE.glb OUT.png");
  process.exit(2);
}

const page = `<!doctype html><html><body style="margin:0;background:#fff">
<script type="importmap">{"imports": {"three": "/three/build/three.module.js",
  "three/addons/": "/three/examples/jsm/"}}</script>
<script type="module">
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { MeshoptDecoder } from "three/addons/libs/meshopt_decoder.module.js";
const W = 640, H = 480;
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setSize(W, H);
renderer.setClearColor(0xffffff, 1);
document.body.appendChild(renderer.domElement);
const loader = new GLTFLoader().setMeshoptDecoder(MeshoptDecoder);
loader.load("/model.glb", (gltf) => {
  const scene = new THREE.Scene();
  scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 2.0));
  const sun = new THREE.DirectionalLight(0xffffff, 1.5);
  sun.position.set(1, 2, 3);
  scene.add(sun);
  scene.add(gltf.scene);
  const box = new THREE.Box3().setFromObject(gltf.scene);
  const size = box.getSize(new THREE.Vector3()).length();
  const centre = box.getCenter(new THREE.Vector3());
  const camera = new THREE.PerspectiveCamera(35, W / H, size / 100, size * 10);
  camera.position.copy(centre).add(new THREE.Vector3(0.6, 0.45, 0.8).normalize().multiplyScalar(size * 1.35));
  camera.lookAt(centre);
  renderer.render(scene, camera);
  let triangles = 0, meshes = 0;
  gltf.scene.traverse((o) => {
    if (!o.isMesh) return;
    meshes += 1;
    const g = o.geometry;
    const n = (g.index ? g.index.count : g.attributes.position.count) / 3;
    triangles += n * (o.isInstancedMesh ? o.count : 1);
  });
  const gl = renderer.getContext();
  const px = new Uint8Array(W * H * 4);
  gl.readPixels(0, 0, W, H, gl.RGBA, gl.UNSIGNED_BYTE, px);
  let covered = 0;
  for (let i = 0; i < px.length; i += 4) if (px[i] < 250 || px[i + 1] < 250 || px[i + 2] < 250) covered++;
  window.result = { triangles, meshes, coverage: covered / (W * H) };
}, undefined, (e) => { window.result = { error: String(e) }; });
</script></body></html>`;

const types = { ".js": "text/javascript", ".html": "text/html", ".glb": "model/gltf-binary" };
const server = createServer((req, res) => {
  const url = decodeURIComponent(req.url.split("?")[0]);
  let file = null;
  if (url === "/" || url === "/index.html") {
    res.writeHead(200, { "content-type": "text/html" });
    return res.end(page);
  }
  if (url === "/model.glb") file = glbPath;
  else if (url.startsWith("/three/")) file = join(here, "node_modules", url.slice(1));
  if (!file || file.includes("..") || !existsSync(file)) {
    res.writeHead(404);
    return res.end();
  }
  const ext = file.slice(file.lastIndexOf("."));
  res.writeHead(200, { "content-type": types[ext] ?? "application/octet-stream" });
  res.end(readFileSync(file));
});
await new Promise((ok) => server.listen(0, "127.0.0.1", ok));
const port = server.address().port;

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
  args: [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
  ],
});
let code = 0;
try {
  const tab = await browser.newPage({ viewport: { width: 640, height: 480 } });
  const messages = [];
  tab.on("console", (m) => messages.push(m.text()));
  tab.on("pageerror", (e) => messages.push(String(e)));
  await tab.goto(`http://127.0.0.1:${port}/`);
  await tab.waitForFunction(() => window.result !== undefined, null, { timeout: 60000 });
  const result = await tab.evaluate(() => window.result);
  writeFileSync(pngPath, await tab.locator("canvas").screenshot());
  if (result.error) {
    console.error(`${glbPath}: ${result.error} ${messages.join(" / ")}`);
    code = 1;
  }
  console.log(JSON.stringify(result));
} finally {
  await browser.close();
  server.close();
}
process.exit(code);
