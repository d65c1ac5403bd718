// Eclat radiosity viewer: draws a GLB written by `eclat` (linear radiance in
// COLOR_0) with three.js, tone-mapped in the shader. Classic script (global
// THREE) so that the static export also works when opened from disk.
// Live mode (window.ECLAT_CONFIG.live) follows the solver over Server-Sent
// Events and fetches new vertex colours from `colors.bin`.
(function () {
  'use strict';
  const config = window.ECLAT_CONFIG || { live: false };
  const $ = (id) => document.getElementById(id);
  // State the browser tests read.
  const eclat = (window.eclat = { ready: false, frames: 0, frameTimes: [], live: null, error: null });

  function fail(e) {
    eclat.error = String(e && e.message ? e.message : e);
    $('error').textContent = eclat.error;
  }

  // ---- GLB container and accessors -------------------------------------
  function parseGlb(buffer) {
    const dv = new DataView(buffer);
    if (buffer.byteLength < 20 || dv.getUint32(0, true) !== 0x46546c67) throw new Error('not a GLB file');
    const jsonLength = dv.getUint32(12, true);
    const json = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 20, jsonLength)));
    const binStart = 20 + jsonLength + 8;
    return { json, buffer, binStart };
  }
  function accessor(glb, index) {
    const a = glb.json.accessors[index];
    const view = glb.json.bufferViews[a.bufferView];
    const components = { SCALAR: 1, VEC2: 2, VEC3: 3, VEC4: 4 }[a.type];
    if (a.normalized || a.sparse) throw new Error('normalized and sparse accessors are not supported');
    const offset = glb.binStart + (view.byteOffset || 0) + (a.byteOffset || 0);
    const n = components * a.count;
    if (view.byteStride && view.byteStride !== components * 4) throw new Error('interleaved accessors are not supported');
    switch (a.componentType) {
      case 5126: return new Float32Array(glb.buffer, offset, n);
      case 5125: return new Uint32Array(glb.buffer, offset, n);
      case 5123: return new Uint16Array(glb.buffer, offset, n);
      default: throw new Error('unsupported accessor component type ' + a.componentType);
    }
  }

  // ---- Scene -------------------------------------------------------------
  const container = $('view');
  const renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  renderer.setSize(container.clientWidth, container.clientHeight);
  renderer.setClearColor(0x202020);
  container.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  const camera = new THREE.PerspectiveCamera(45, container.clientWidth / container.clientHeight, 0.001, 1000);
  eclat.cameraPosition = () => camera.position.toArray();
  const uniforms = { exposure: { value: 0 }, gamma: { value: 2.2 }, tonemap: { value: 0 } };
  const material = new THREE.ShaderMaterial({
    uniforms,
    vertexShader: `
      attribute vec3 radiance;
      varying vec3 vRadiance;
      void main() {
        vRadiance = radiance;
        gl_Position = projectionMatrix * modelViewMatrix * vec4(position, 1.0);
      }`,
    fragmentShader: `
      uniform float exposure;
      uniform float gamma;
      uniform int tonemap;
      varying vec3 vRadiance;
      void main() {
        vec3 c = max(vRadiance, 0.0) * exp2(exposure);
        if (tonemap == 1) c = c / (1.0 + c);
        gl_FragColor = vec4(pow(clamp(c, 0.0, 1.0), vec3(1.0 / gamma)), 1.0);
      }`,
    side: THREE.FrontSide,
  });
  const lineMaterial = new THREE.LineBasicMaterial({ color: 0x000000, transparent: true, opacity: 0.5 });

  let parts = [];          // { smooth, flat (lazy), lines, vStart, vCount, tStart, tCount, positions, indices }
  let colors = null;       // Float32Array: radiance of every vertex (solution order)
  let triangleColors = null; // Float32Array: element radiance of every triangle
  let sceneCamera = null;  // { matrix, yfov }
  const bounds = new THREE.Box3();

  function build(glb) {
    const json = glb.json;
    let nv = 0, nt = 0;
    const prims = [];
    for (const node of json.nodes || []) {
      if (node.camera !== undefined && !sceneCamera) {
        const c = json.cameras[node.camera];
        if (c.type === 'perspective') {
          const m = new THREE.Matrix4();
          if (node.matrix) m.fromArray(node.matrix);
          else m.compose(new THREE.Vector3().fromArray(node.translation || [0, 0, 0]),
            new THREE.Quaternion().fromArray(node.rotation || [0, 0, 0, 1]), new THREE.Vector3(1, 1, 1));
          sceneCamera = { matrix: m, yfov: c.perspective.yfov };
        }
      }
      if (node.mesh === undefined) continue;
      for (const p of json.meshes[node.mesh].primitives) {
        if ((p.mode === undefined ? 4 : p.mode) !== 4 || p.attributes.COLOR_0 === undefined) continue;
        const radianceIndex = p.attributes._RADIANCE !== undefined ? p.attributes._RADIANCE : p.attributes.COLOR_0;
        const colorAccessor = json.accessors[radianceIndex];
        const vStart = (colorAccessor.byteOffset || 0) / 12;
        const vCount = colorAccessor.count;
        const tCount = json.accessors[p.indices].count / 3;
        prims.push({ name: node.name, p, radianceIndex, vStart, vCount, tStart: nt, tCount });
        nv = Math.max(nv, vStart + vCount);
        nt += tCount;
      }
    }
    colors = new Float32Array(nv * 3);
    triangleColors = new Float32Array(nt * 3);
    for (const q of prims) {
      const positions = accessor(glb, q.p.attributes.POSITION);
      const indices = accessor(glb, q.p.indices);
      colors.set(accessor(glb, q.radianceIndex), q.vStart * 3);
      const extras = q.p.extras || {};
      if (extras.eclat_triangle_radiance !== undefined) {
        triangleColors.set(accessor(glb, extras.eclat_triangle_radiance), q.tStart * 3);
      }
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.BufferAttribute(positions, 3));
      const radiance = new THREE.BufferAttribute(colors.subarray(q.vStart * 3, (q.vStart + q.vCount) * 3), 3);
      radiance.setUsage(THREE.DynamicDrawUsage);
      g.setAttribute('radiance', radiance);
      g.setIndex(new THREE.BufferAttribute(indices, 1));
      g.computeBoundingBox();
      g.computeBoundingSphere();
      bounds.union(g.boundingBox);
      const smooth = new THREE.Mesh(g, material);
      smooth.name = q.name || '';
      scene.add(smooth);
      let lines = null;
      if (extras.eclat_edges !== undefined) {
        const lg = new THREE.BufferGeometry();
        lg.setAttribute('position', g.getAttribute('position'));
        lg.setIndex(new THREE.BufferAttribute(accessor(glb, extras.eclat_edges), 1));
        lines = new THREE.LineSegments(lg, lineMaterial);
      } else {
        lines = new THREE.LineSegments(new THREE.WireframeGeometry(g), lineMaterial);
      }
      lines.visible = false;
      scene.add(lines);
      parts.push(Object.assign({ smooth, flat: null, lines, positions, indices }, q));
    }
    eclat.vertices = nv;
    eclat.triangles = nt;
    eclat.parts = parts.length;
  }

  // Flat shading: a non-indexed copy whose three corners carry the element's value.
  function flatMesh(part) {
    if (!part.flat) {
      const n = part.tCount * 3;
      const pos = new Float32Array(n * 3);
      for (let k = 0; k < n; k++) {
        const v = part.indices[k] * 3;
        pos[3 * k] = part.positions[v]; pos[3 * k + 1] = part.positions[v + 1]; pos[3 * k + 2] = part.positions[v + 2];
      }
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.BufferAttribute(pos, 3));
      g.setAttribute('radiance', new THREE.BufferAttribute(new Float32Array(n * 3), 3));
      part.flat = new THREE.Mesh(g, material);
      scene.add(part.flat);
      fillFlat(part);
    }
    return part.flat;
  }
  function fillFlat(part) {
    if (!part.flat) return;
    const attr = part.flat.geometry.getAttribute('radiance');
    const out = attr.array;
    for (let t = 0; t < part.tCount; t++) {
      const s = (part.tStart + t) * 3;
      for (let c = 0; c < 3; c++) {
        out[9 * t + c] = out[9 * t + 3 + c] = out[9 * t + 6 + c] = triangleColors[s + c];
      }
    }
    attr.needsUpdate = true;
  }
  function applyDisplay() {
    const flat = $('flat').checked;
    for (const part of parts) {
      part.smooth.visible = !flat;
      if (flat) flatMesh(part).visible = true;
      else if (part.flat) part.flat.visible = false;
      part.lines.visible = $('wireframe').checked;
    }
  }

  // ---- Controls ----------------------------------------------------------
  const keys = new Set();
  let yaw = 0, pitch = 0, dragging = false, lastX = 0, lastY = 0;
  const target = new THREE.Vector3();
  const diagonal = () => Math.max(bounds.getSize(new THREE.Vector3()).length(), 1e-6);

  function syncAngles() {
    const e = new THREE.Euler().setFromQuaternion(camera.quaternion, 'YXZ');
    yaw = e.y; pitch = e.x;
  }
  function applyAngles() {
    camera.quaternion.setFromEuler(new THREE.Euler(pitch, yaw, 0, 'YXZ'));
  }
  function jumpToSceneCamera() {
    if (sceneCamera) {
      const s = new THREE.Vector3();
      sceneCamera.matrix.decompose(camera.position, camera.quaternion, s);
      camera.fov = THREE.MathUtils.radToDeg(sceneCamera.yfov);
    } else {
      const c = bounds.getCenter(new THREE.Vector3());
      camera.position.copy(c).add(new THREE.Vector3(0, 0, diagonal()));
      camera.lookAt(c);
    }
    camera.near = diagonal() * 1e-3;
    camera.far = diagonal() * 100;
    camera.updateProjectionMatrix();
    syncAngles();
    const forward = new THREE.Vector3(0, 0, -1).applyQuaternion(camera.quaternion);
    const toCenter = bounds.getCenter(new THREE.Vector3()).sub(camera.position);
    target.copy(camera.position).addScaledVector(forward, Math.max(forward.dot(toCenter), diagonal() * 0.1));
  }

  const canvas = renderer.domElement;
  canvas.addEventListener('pointerdown', (e) => { dragging = true; lastX = e.clientX; lastY = e.clientY; });
  window.addEventListener('pointerup', () => { dragging = false; });
  window.addEventListener('pointermove', (e) => {
    if (!dragging) return;
    const dx = e.clientX - lastX, dy = e.clientY - lastY;
    lastX = e.clientX; lastY = e.clientY;
    yaw -= dx * 0.004;
    pitch = Math.max(-1.55, Math.min(1.55, pitch - dy * 0.004));
    if ($('mode').value === 'orbit') {
      const r = camera.position.distanceTo(target);
      applyAngles();
      const back = new THREE.Vector3(0, 0, 1).applyQuaternion(camera.quaternion);
      camera.position.copy(target).addScaledVector(back, r);
    } else {
      applyAngles();
    }
  });
  canvas.addEventListener('wheel', (e) => {
    e.preventDefault();
    const f = Math.exp(e.deltaY * 0.001);
    camera.position.sub(target).multiplyScalar(f).add(target);
  }, { passive: false });
  window.addEventListener('keydown', (e) => { keys.add(e.key.toLowerCase()); });
  window.addEventListener('keyup', (e) => { keys.delete(e.key.toLowerCase()); });
  window.addEventListener('blur', () => keys.clear());

  function move(dt) {
    const speed = diagonal() * 0.25 * dt;
    const forward = new THREE.Vector3(0, 0, -1).applyQuaternion(camera.quaternion);
    const right = new THREE.Vector3(1, 0, 0).applyQuaternion(camera.quaternion);
    const up = new THREE.Vector3(0, 1, 0);
    const d = new THREE.Vector3();
    if (keys.has('w')) d.add(forward);
    if (keys.has('s')) d.sub(forward);
    if (keys.has('d')) d.add(right);
    if (keys.has('a')) d.sub(right);
    if (keys.has('e')) d.add(up);
    if (keys.has('q')) d.sub(up);
    if (d.lengthSq() > 0) {
      d.normalize().multiplyScalar(speed);
      camera.position.add(d);
      target.add(d);
    }
  }

  // ---- UI ----------------------------------------------------------------
  function bindUi() {
    const exposure = $('exposure'), gamma = $('gamma');
    exposure.addEventListener('input', () => { uniforms.exposure.value = +exposure.value; $('exposure-value').textContent = (+exposure.value).toFixed(1); });
    gamma.addEventListener('input', () => { uniforms.gamma.value = +gamma.value; $('gamma-value').textContent = (+gamma.value).toFixed(2); });
    $('tonemap').addEventListener('change', () => { uniforms.tonemap.value = +$('tonemap').value; });
    $('wireframe').addEventListener('change', applyDisplay);
    $('flat').addEventListener('change', applyDisplay);
    $('scene-camera').addEventListener('click', jumpToSceneCamera);
    window.addEventListener('resize', () => {
      renderer.setSize(container.clientWidth, container.clientHeight);
      camera.aspect = container.clientWidth / container.clientHeight;
      camera.updateProjectionMatrix();
    });
  }

  // ---- Live refinement ---------------------------------------------------
  function startLive() {
    let shown = -1, fetching = false, wanted = -1, wantedMesh = eclat.mesh || 0;
    async function fetchUpdates() {
      fetching = true;
      try {
        while (wantedMesh > eclat.mesh || wanted > shown) {
          if (wantedMesh > eclat.mesh) {
            const buffer = await loadSolution();
            clearParts();
            build(parseGlb(buffer));
            applyDisplay();
            eclat.meshesLoaded = (eclat.meshesLoaded || 0) + 1;
            continue;
          }
          const gen = wanted;
          const r = await fetch('colors.bin?gen=' + gen, { cache: 'no-store' });
          if (!r.ok) throw new Error('colors.bin: HTTP ' + r.status);
          const data = new Float32Array(await r.arrayBuffer());
          if (data.length === colors.length + triangleColors.length) {
            colors.set(data.subarray(0, colors.length));
            triangleColors.set(data.subarray(colors.length));
            for (const part of parts) {
              part.smooth.geometry.getAttribute('radiance').needsUpdate = true;
              fillFlat(part);
            }
          } // else: colours of a newer mesh, which the next round loads
          shown = gen;
          eclat.shownGeneration = gen;
        }
      } catch (e) { fail(e); }
      fetching = false;
    }
    const events = new EventSource('events');
    events.onmessage = (m) => {
      const s = JSON.parse(m.data);
      eclat.live = s;
      const unshot = s.unshot === null ? 'n/a' : s.unshot.toExponential(3);
      $('live').textContent =
        `${s.phase} (${s.solver}, ${s.elements} elements)\n` +
        `iteration  ${s.iteration}\nunshot     ${unshot}\nelapsed    ${s.elapsed.toFixed(2)} s`;
      wanted = Math.max(wanted, s.generation);
      wantedMesh = Math.max(wantedMesh, s.mesh);
      if (!fetching) fetchUpdates();
    };
    events.onerror = () => { if (eclat.live && eclat.live.done) events.close(); };
  }

  // ---- Frame loop --------------------------------------------------------
  let last = performance.now();
  function frame(now) {
    const dt = Math.min((now - last) / 1000, 0.1);
    eclat.frameTimes.push(now - last);
    if (eclat.frameTimes.length > 240) eclat.frameTimes.shift();
    last = now;
    move(dt);
    renderer.render(scene, camera);
    eclat.frames++;
    eclat.ready = true;
    if (eclat.frames % 30 === 0) {
      const t = eclat.frameTimes.slice(-30).reduce((a, b) => a + b, 0) / 30;
      $('stats').textContent = `${eclat.triangles} triangles, ${eclat.vertices} vertices\nframe ${t.toFixed(1)} ms (${(1000 / t).toFixed(1)} fps)`;
    }
    requestAnimationFrame(frame);
  }

  async function loadSolution() {
    if (window.ECLAT_SOLUTION_BASE64) {
      const s = atob(window.ECLAT_SOLUTION_BASE64);
      const bytes = new Uint8Array(s.length);
      for (let i = 0; i < s.length; i++) bytes[i] = s.charCodeAt(i);
      return bytes.buffer;
    }
    const r = await fetch('solution.glb', { cache: 'no-store' });
    if (!r.ok) throw new Error('solution.glb: HTTP ' + r.status);
    eclat.mesh = +(r.headers.get('X-Eclat-Mesh') || 0);
    return r.arrayBuffer();
  }

  // A new mesh (hierarchical refinement): drop the old parts, load the new one.
  function clearParts() {
    for (const part of parts) {
      for (const o of [part.smooth, part.flat, part.lines]) {
        if (!o) continue;
        scene.remove(o);
        o.geometry.dispose();
      }
    }
    parts = [];
    bounds.makeEmpty();
  }

  loadSolution().then((buffer) => {
    const t0 = performance.now();
    build(parseGlb(buffer));
    eclat.buildMs = performance.now() - t0;
    jumpToSceneCamera();
    camera.aspect = container.clientWidth / container.clientHeight;
    camera.updateProjectionMatrix();
    bindUi();
    if (config.live) startLive();
    requestAnimationFrame(frame);
  }).catch(fail);
})();
