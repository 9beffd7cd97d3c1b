// The 3D view of a msos prediction page (src/io/html.rs writes the page and says what it embeds).
// Units are metres; the scene is the record's camera frame (OpenCV: x right, y down, z forward),
// shown in three.js's (y up, looking down -z) through the group `opencv` = diag(1, -1, -1).
(function () {
  'use strict';
  const T = window.MSOS_THREE;
  const host = document.getElementById('view3d');

  function fail(reason) {
    document.body.dataset.viewer = 'error';
    const p = document.createElement('p');
    p.className = 'error';
    p.textContent = '3D view unavailable: ' + reason;
    host.replaceChildren(p);
  }

  function embeddedBytes(id) {
    const text = document.getElementById(id).textContent.trim();
    const binary = atob(text);
    const bytes = new Uint8Array(binary.length);
    for (let i = 0; i < binary.length; i++) bytes[i] = binary.charCodeAt(i);
    return bytes;
  }

  // Row-major 4x4 from the record's RT into a three.js matrix.
  function matrixFromRows(rows) {
    const m = new T.Matrix4();
    m.set(...rows[0], ...rows[1], ...rows[2], ...rows[3]);
    return m;
  }

  // The camera's frustum as lines from the origin to the image corners at `depth` metres.
  function frustum(k, size, depth) {
    const [w, h] = size;
    const corners = [[0, 0], [w, 0], [w, h], [0, h]].map(([u, v]) => [(u - k.cx) / k.fx * depth, (v - k.cy) / k.fy * depth, depth]);
    const points = [];
    for (const c of corners) points.push(0, 0, 0, ...c);
    for (let i = 0; i < 4; i++) points.push(...corners[i], ...corners[(i + 1) % 4]);
    const geometry = new T.BufferGeometry();
    geometry.setAttribute('position', new T.Float32BufferAttribute(points, 3));
    return new T.LineSegments(geometry, new T.LineBasicMaterial({ color: 0x333333 }));
  }

  // The photo on the plane z = depth, where the image's pixels project (camera frame).
  function backdrop(k, size, depth, jpegBytes) {
    const [w, h] = size;
    const width = w / k.fx * depth;
    const height = h / k.fy * depth;
    const url = URL.createObjectURL(new Blob([jpegBytes], { type: 'image/jpeg' }));
    const texture = new T.TextureLoader().load(url, () => { URL.revokeObjectURL(url); render(); });
    texture.colorSpace = T.SRGBColorSpace;
    const plane = new T.Mesh(new T.PlaneGeometry(width, height), new T.MeshBasicMaterial({ map: texture, side: T.DoubleSide, transparent: true, opacity: 0.85 }));
    // PlaneGeometry lies in its x-y plane facing +z with the image's top at +y; in the camera frame
    // the image's top is -y and the plane faces the camera (-z): the same diag(1, -1, -1).
    const centre = new T.Vector3(((w / 2) - k.cx) / k.fx * depth, ((h / 2) - k.cy) / k.fy * depth, depth);
    plane.matrixAutoUpdate = false;
    plane.matrix.makeScale(1, -1, -1).setPosition(centre);
    return plane;
  }

  let renderer, scene, camera, controls;
  function render() {
    if (renderer) renderer.render(scene, camera);
  }

  try {
    if (!T) throw new Error('three.js did not load');
    const record = JSON.parse(document.getElementById('msos-record').textContent);
    const k = record.intrinsics;
    const size = record.image_size;
    const ok = record.objects.filter((o) => o.status === 'ok' && o.RT && o.scales);
    // A stray far detection must not decide the view: the median depth does.
    const depths = ok.map((o) => o.RT[2][3]).sort((a, b) => a - b);
    const typical = depths.length ? depths[Math.floor(depths.length / 2)] : 1.0;
    const far = depths.length ? depths[depths.length - 1] : 1.0;

    renderer = new T.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    renderer.setPixelRatio(window.devicePixelRatio || 1);
    host.appendChild(renderer.domElement);
    scene = new T.Scene();
    scene.background = new T.Color(0xf4f4f4);
    scene.add(new T.HemisphereLight(0xffffff, 0x888888, 2.0));
    const sun = new T.DirectionalLight(0xffffff, 1.5);
    sun.position.set(1, 2, 1);
    scene.add(sun);

    const opencv = new T.Group();
    opencv.matrixAutoUpdate = false;
    opencv.matrix.makeScale(1, -1, -1);
    scene.add(opencv);
    opencv.add(frustum(k, size, Math.min(0.25, typical * 0.3)));
    opencv.add(backdrop(k, size, Math.min(far, 3 * typical) * 1.25, embeddedBytes('msos-backdrop')));
    for (const o of ok) {
      const [sx, sy, sz] = o.scales;
      const box = new T.LineSegments(new T.EdgesGeometry(new T.BoxGeometry(sx, sy, sz)), new T.LineBasicMaterial({ color: 0x111111 }));
      box.matrixAutoUpdate = false;
      box.matrix.copy(matrixFromRows(o.RT));
      opencv.add(box);
    }

    // The orbit target: between the camera and the objects' median centre (or 1 m ahead); the
    // first view from above and to the side, so both the camera and the objects' depths are seen.
    const median = (values) => values.sort((a, b) => a - b)[Math.floor(values.length / 2)];
    const centre = ok.length
      ? new T.Vector3(median(ok.map((o) => o.RT[0][3])), -median(ok.map((o) => o.RT[1][3])), -median(ok.map((o) => o.RT[2][3])))
      : new T.Vector3(0, 0, -1);
    const target = centre.clone().multiplyScalar(0.6);
    const vfov = 2 * Math.atan(size[1] / 2 / k.fy) * 180 / Math.PI;
    camera = new T.PerspectiveCamera(vfov, 4 / 3, 0.01, 100);
    controls = new T.OrbitControls(camera, renderer.domElement);
    const distance = Math.max(centre.length(), 0.3);
    function viewFromSide() {
      camera.position.copy(target).add(new T.Vector3(0.95 * distance, 0.55 * distance, 0.35 * distance));
      controls.target.copy(target);
      controls.update();
    }
    function viewFromCamera() {
      // At the camera's centre (a hair behind it: OrbitControls needs a distance), down the
      // optical axis, with the camera's vertical field of view: the photo's own view.
      camera.position.set(0, 0, 1e-4);
      controls.target.set(0, 0, -distance);
      controls.update();
      render();
    }
    viewFromSide();
    controls.addEventListener('change', render);
    document.getElementById('from-camera').addEventListener('click', viewFromCamera);

    function resize() {
      const width = host.clientWidth || 640;
      const height = host.clientHeight || 480;
      renderer.setSize(width, height, false);
      camera.aspect = width / height;
      camera.updateProjectionMatrix();
      render();
    }
    new ResizeObserver(resize).observe(host);
    resize();

    const glb = embeddedBytes('msos-scene-glb');
    new T.GLTFLoader().parse(glb.buffer, '', (gltf) => {
      // The .glb's root node turns its camera-frame meshes into glTF's axes (src/io/glb.rs), the
      // same turn as `opencv`: the scene goes in as it is.
      scene.add(gltf.scene);
      let meshes = 0;
      gltf.scene.traverse((node) => { if (node.isMesh) meshes++; });
      render();
      document.body.dataset.meshes = String(meshes);
      document.body.dataset.boxes = String(ok.length);
      document.body.dataset.viewer = 'ready';
    }, (err) => fail('the scene .glb did not load: ' + (err && err.message ? err.message : err)));
  } catch (err) {
    fail(err && err.message ? err.message : String(err));
  }
})();
