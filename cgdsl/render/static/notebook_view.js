// cgdsl notebook view: a tiny WebGL orbit viewer for one cell's output (no library, no
// network). The Python side fills __CGDSL_ID__ and __CGDSL_DATA__.
(function () {
  "use strict";
  const root = document.getElementById("__CGDSL_ID__");
  const data = __CGDSL_DATA__;
  const canvas = root.querySelector("canvas");
  const gl = canvas.getContext("webgl2", { antialias: true, preserveDrawingBuffer: true });
  if (!gl) {
    canvas.style.display = "none";
    root.querySelector(".cgdsl-fallback").style.display = "block";
    return;
  }
  function decode(s, T) {
    const bin = atob(s), buf = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) buf[i] = bin.charCodeAt(i);
    return new T(buf.buffer);
  }
  function shader(type, src) {
    const s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    return s;
  }
  function program(vs, fs) {
    const p = gl.createProgram();
    gl.attachShader(p, shader(gl.VERTEX_SHADER, vs));
    gl.attachShader(p, shader(gl.FRAGMENT_SHADER, fs));
    gl.linkProgram(p);
    return p;
  }
  const meshProg = program(
    "#version 300 es\nin vec3 p; in vec3 n; uniform mat4 mvp; uniform mat4 mv; out vec3 vn;\n" +
    "void main() { vn = (mv * vec4(n, 0.0)).xyz; gl_Position = mvp * vec4(p, 1.0); }",
    "#version 300 es\nprecision mediump float; in vec3 vn; uniform vec3 col; out vec4 o;\n" +
    "void main() { vec3 N = normalize(vn); if (!gl_FrontFacing) N = -N;\n" +
    "  float d = max(dot(N, normalize(vec3(-0.45, 0.6, 0.66))), 0.0);\n" +
    "  float f = max(dot(N, normalize(vec3(0.6, -0.2, 0.77))), 0.0);\n" +
    "  o = vec4(col * (0.30 + 0.56 * d + 0.22 * f), 1.0); }");
  const lineProg = program(
    "#version 300 es\nin vec3 p; in vec3 c; uniform mat4 mvp; out vec3 vc;\n" +
    "void main() { vc = c; gl_Position = mvp * vec4(p, 1.0); gl_Position.z -= 0.0005 * gl_Position.w; }",
    "#version 300 es\nprecision mediump float; in vec3 vc; out vec4 o; void main() { o = vec4(vc, 1.0); }");
  function buffer(arr, target) {
    const b = gl.createBuffer();
    gl.bindBuffer(target, b);
    gl.bufferData(target, arr, gl.STATIC_DRAW);
    return b;
  }
  const meshes = data.meshes.map((m) => ({
    p: buffer(decode(m.p, Float32Array), gl.ARRAY_BUFFER),
    n: buffer(decode(m.n, Float32Array), gl.ARRAY_BUFFER),
    i: buffer(decode(m.i, Uint32Array), gl.ELEMENT_ARRAY_BUFFER),
    count: m.count, color: m.color }));
  const lines = data.lines.map((l) => ({
    p: buffer(decode(l.p, Float32Array), gl.ARRAY_BUFFER),
    c: buffer(decode(l.c, Float32Array), gl.ARRAY_BUFFER), count: l.count,
    mode: l.points ? gl.POINTS : gl.LINES }));
  function attrib(prog, name, buf) {
    const loc = gl.getAttribLocation(prog, name);
    if (loc < 0) return;
    gl.bindBuffer(gl.ARRAY_BUFFER, buf);
    gl.enableVertexAttribArray(loc);
    gl.vertexAttribPointer(loc, 3, gl.FLOAT, false, 0, 0);
  }
  function mul(a, b) {  // column-major 4x4
    const o = new Float32Array(16);
    for (let c = 0; c < 4; c++)
      for (let r = 0; r < 4; r++) {
        let s = 0;
        for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
        o[c * 4 + r] = s;
      }
    return o;
  }
  const view = { yaw: -Math.PI / 4, pitch: 0.6, dist: 3.3 * data.radius, panX: 0, panY: 0 };
  function matrices() {
    const cy = Math.cos(view.yaw), sy = Math.sin(view.yaw);
    const cp = Math.cos(view.pitch), sp = Math.sin(view.pitch);
    const back = [cp * -sy, -cp * cy, sp];          // from the centre towards the eye (Z up)
    const right = [cy, -sy, 0];
    const up = [back[1] * right[2] - back[2] * right[1], back[2] * right[0] - back[0] * right[2],
                back[0] * right[1] - back[1] * right[0]];
    const c = data.center;
    const t = [c[0] + right[0] * view.panX + up[0] * view.panY,
               c[1] + right[1] * view.panX + up[1] * view.panY,
               c[2] + up[2] * view.panY];
    const eye = [t[0] + back[0] * view.dist, t[1] + back[1] * view.dist, t[2] + back[2] * view.dist];
    const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    const mv = new Float32Array([right[0], up[0], back[0], 0, right[1], up[1], back[1], 0,
      right[2], up[2], back[2], 0, -dot(right, eye), -dot(up, eye), -dot(back, eye), 1]);
    const aspect = canvas.width / canvas.height, f = 1 / Math.tan((35 / 2) * Math.PI / 180);
    const near = view.dist / 100, far = view.dist * 10;
    const pr = new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) / (near - far), -1,
      0, 0, (2 * far * near) / (near - far), 0]);
    return { mv, mvp: mul(pr, mv) };
  }
  let pending = false;
  function draw() {
    pending = false;
    const m = matrices();
    gl.viewport(0, 0, canvas.width, canvas.height);
    gl.clearColor(0.97, 0.97, 0.975, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    gl.useProgram(meshProg);
    gl.uniformMatrix4fv(gl.getUniformLocation(meshProg, "mvp"), false, m.mvp);
    gl.uniformMatrix4fv(gl.getUniformLocation(meshProg, "mv"), false, m.mv);
    for (const s of meshes) {
      attrib(meshProg, "p", s.p);
      attrib(meshProg, "n", s.n);
      gl.uniform3fv(gl.getUniformLocation(meshProg, "col"), s.color);
      gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, s.i);
      gl.drawElements(gl.TRIANGLES, s.count, gl.UNSIGNED_INT, 0);
    }
    gl.useProgram(lineProg);
    gl.uniformMatrix4fv(gl.getUniformLocation(lineProg, "mvp"), false, m.mvp);
    for (const l of lines) {
      attrib(lineProg, "p", l.p);
      attrib(lineProg, "c", l.c);
      gl.drawArrays(l.mode, 0, l.count);
    }
    root.dataset.frames = String(Number(root.dataset.frames || 0) + 1);
  }
  function request() { if (!pending) { pending = true; requestAnimationFrame(draw); } }
  let drag = null;
  canvas.addEventListener("pointerdown", (e) => {
    drag = { x: e.clientX, y: e.clientY, pan: e.button !== 0 || e.shiftKey };
    canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX; drag.y = e.clientY;
    if (drag.pan) {
      const k = view.dist / canvas.height;
      view.panX -= dx * k; view.panY += dy * k;
    } else {
      view.yaw += dx * 0.01;
      view.pitch = Math.max(-1.55, Math.min(1.55, view.pitch + dy * 0.01));
    }
    request();
  });
  canvas.addEventListener("pointerup", () => { drag = null; });
  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    view.dist *= Math.exp(e.deltaY * 0.001);
    request();
  }, { passive: false });
  request();
})();
