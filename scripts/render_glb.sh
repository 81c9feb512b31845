#!/usr/bin/env bash
# Renders a glTF binary (pina_export's avatar.glb) with a real glTF viewer, three.js's
# GLTFLoader in headless Chromium (both Debian packages, installed when missing), to
# check and show what other tools make of the file: the left half is the bind pose,
# the right half the file's first animation clip at --time seconds (its skinning as
# three.js computes it, not pina_ceres).
#
#   scripts/render_glb.sh avatar.glb preview.png [--time=1.0] [--width=960] [--height=640]
#
# Exit status non-zero when the file does not load (the page's error is printed).
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: $0 FILE.glb OUT.png [--time=SECONDS] [--width=PIXELS] [--height=PIXELS]" >&2
  exit 2
fi
glb=$1
out=$2
shift 2
time_seconds=1.0
width=960
height=640
for arg in "$@"; do
  case $arg in
    --time=*) time_seconds=${arg#*=} ;;
    --width=*) width=${arg#*=} ;;
    --height=*) height=${arg#*=} ;;
    *) echo "error: unknown argument $arg" >&2; exit 2 ;;
  esac
done
if [ ! -r "$glb" ]; then
  echo "error: $glb: cannot be read (expected a glTF binary, e.g. from pina_export)" >&2
  exit 1
fi
"$(dirname "$0")"/install_deps.sh chromium libjs-three >/dev/null
three=/usr/share/javascript/three
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The file is inlined (base64) so that the page needs no file access or server.
{
  cat <<EOF
<!DOCTYPE html><html><head><meta charset="utf-8"><style>body{margin:0;background:#dfe4ea}</style>
<script>$(cat "$three/three.min.js")</script>
<script>$(cat "$three/examples/js/loaders/GLTFLoader.js")</script>
</head><body><script>
const kWidth = $width, kHeight = $height, kTime = $time_seconds;
const kGlb = "$(base64 -w0 "$glb")";
EOF
  cat <<'EOF'
function report(text) {
  document.title = text;
  const div = document.createElement('div');
  div.style = 'position:absolute;left:8px;bottom:8px;font:14px sans-serif;color:#333';
  div.textContent = text;
  document.body.appendChild(div);
}
const bytes = Uint8Array.from(atob(kGlb), c => c.charCodeAt(0)).buffer;
const renderer = new THREE.WebGLRenderer({antialias: true, preserveDrawingBuffer: true});
renderer.setSize(kWidth, kHeight);
renderer.setClearColor(0xdfe4ea);
renderer.setScissorTest(true);
document.body.appendChild(renderer.domElement);
function makeScene(gltf) {
  const scene = new THREE.Scene();
  scene.add(new THREE.HemisphereLight(0xffffff, 0x606060, 0.45));
  const sun = new THREE.DirectionalLight(0xffffff, 0.75);
  sun.position.set(1.5, 2, 2.5);
  scene.add(sun);
  scene.add(gltf.scene);
  return scene;
}
function frame(object, aspect) {
  const box = new THREE.Box3().setFromObject(object);
  const center = box.getCenter(new THREE.Vector3());
  const size = box.getSize(new THREE.Vector3());
  const camera = new THREE.PerspectiveCamera(30, aspect, 0.01, 100);
  const distance = 1.25 * Math.max(size.y, size.x / aspect) / (2 * Math.tan(Math.PI / 12));
  // A three-quarter view from slightly above shows the depth of the pose.
  camera.position.set(center.x + 0.45 * distance, center.y + 0.15 * distance,
                      center.z + 0.88 * distance);
  camera.lookAt(center);
  return camera;
}
const loader = new THREE.GLTFLoader();
loader.parse(bytes.slice(0), '', bind => {
  loader.parse(bytes.slice(0), '', posed => {
    const half = Math.floor(kWidth / 2), aspect = half / kHeight;
    const bindScene = makeScene(bind), posedScene = makeScene(posed);
    const camera = frame(bind.scene, aspect);
    let skins = 0, joints = 0;
    bind.scene.traverse(o => { if (o.isSkinnedMesh) { ++skins; joints = o.skeleton.bones.length; } });
    let label = 'bind pose';
    if (posed.animations.length > 0) {
      const mixer = new THREE.AnimationMixer(posed.scene);
      mixer.clipAction(posed.animations[0]).play();
      mixer.setTime(kTime);
      label = 'clip "' + posed.animations[0].name + '" at ' + kTime + ' s';
    }
    renderer.setViewport(0, 0, half, kHeight);
    renderer.setScissor(0, 0, half, kHeight);
    renderer.render(bindScene, camera);
    renderer.setViewport(half, 0, kWidth - half, kHeight);
    renderer.setScissor(half, 0, kWidth - half, kHeight);
    renderer.render(posedScene, camera);
    report('three.js r' + THREE.REVISION + ' GLTFLoader: ' + skins + ' skinned mesh, ' +
           joints + ' joints; left: bind pose, right: ' + label);
  }, e => report('error: ' + e));
}, e => report('error: ' + e));
</script></body></html>
EOF
} >"$work/page.html"
# Software WebGL (no GPU here); the virtual time budget lets the page finish first.
chromium --headless=new --no-sandbox --disable-gpu --use-angle=swiftshader \
  --enable-unsafe-swiftshader --hide-scrollbars --window-size="$width,$height" \
  --virtual-time-budget=20000 --screenshot="$work/shot.png" --dump-dom \
  "file://$work/page.html" >"$work/dom.html" 2>"$work/chromium.log" || {
  echo "error: chromium failed on $glb (log: $(tail -3 "$work/chromium.log"))" >&2
  exit 1
}
title=$(sed -n 's:.*<title>\(.*\)</title>.*:\1:p' "$work/dom.html" | head -1)
if [[ -z "$title" || "$title" == error:* ]]; then
  echo "error: $glb: three.js could not load it (${title:-no result})" >&2
  exit 1
fi
mv "$work/shot.png" "$out.tmp" && mv "$out.tmp" "$out"
echo "render_glb: $title; wrote $out"
