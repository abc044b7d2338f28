// Decodes a meshopt-compressed glTF/GLB with gltf-transform (its EXT_meshopt_compression reader
// and meshoptimizer's own decoder, both independent of bubblemesh's writer) and writes it back
// uncompressed and dequantized: f32 positions and normals, the node matrices as written (so a
// quantized mesh keeps its dequantization matrix and the decoded file tests it too).
// Usage: node scripts/gltf/decode.mjs IN.glb OUT.glb   (after `npm ci` in scripts/gltf)
// Prints one JSON line: what the input required and the decoded triangle count.
import { NodeIO } from "@gltf-transform/core";
import { ALL_EXTENSIONS } from "@gltf-transform/extensions";
import { dequantize } from "@gltf-transform/functions";
import { MeshoptDecoder } from "meshoptimizer";

const [input, output] = process.argv.slice(2);
if (!input || !output) {
  console.error("usage: node decode.mjs IN.glb OUT.glb");
  process.exit(2);
}
await MeshoptDecoder.ready;
const io = new NodeIO()
  .registerExtensions(ALL_EXTENSIONS)
  .registerDependencies({ "meshopt.decoder": MeshoptDecoder });
const json = await io.readAsJSON(input);
const required = json.json.extensionsRequired ?? [];
const doc = await io.readJSON(json);
for (const ext of doc.getRoot().listExtensionsUsed()) {
  if (ext.extensionName === "EXT_meshopt_compression") ext.dispose();
}
await doc.transform(dequantize());
let triangles = 0;
for (const mesh of doc.getRoot().listMeshes()) {
  for (const prim of mesh.listPrimitives()) {
    if (prim.getMode() === 4) triangles += prim.getIndices().getCount() / 3;
  }
}
await io.write(output, doc);
console.log(JSON.stringify({ input, output, required, triangles }));
