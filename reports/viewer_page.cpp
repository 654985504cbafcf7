// The viewer's block of report.html (viewer.hpp): the controls, the packed data as base64 text in
// non-executed <script> elements, three.js inlined, and the script that decodes and plays it.
#include <sstream>

#include "reports/escape.hpp"
#include "reports/viewer.hpp"

namespace lipbench::reports {
namespace {

const char* kViewerCss = R"(.lbv{border:1px solid #ddd;padding:.6em;margin:1em 0;background:#fcfcfc}
.lbv-bar{display:flex;flex-wrap:wrap;gap:.4em 1em;align-items:center;font-size:.9em}.lbv-bar input[type=range]{flex:1;min-width:12em}
.lbv-labels{display:flex;font-size:.85em;font-weight:600;margin-top:.5em}.lbv-labels div{text-align:center;overflow:hidden;white-space:nowrap}
.lbv-stage{min-height:120px;background:#fff}.lbv-stage canvas{display:block}.lbv-msg{padding:2em 1em;color:#8a1f11;font-weight:600;text-align:center;background:#fff4f2;border:1px solid #e8c4bd}
.lbv-plot{margin-top:.5em}.lbv-plot svg{cursor:crosshair;background:#fff;border:1px solid #eee}.lbv-legend{display:inline-flex;align-items:center;gap:.3em}
.lbv-ramp{display:inline-block;width:8em;height:.8em;background:linear-gradient(90deg,#30123b,#1ba3e3,#67e85a,#f9be32,#cc1a0c)})";

// The script: no "</script" and no "<table" anywhere in it (render_html wraps tables).
const char* kViewerJs = R"JS((function () {
  'use strict';
  var root = document.getElementById('lbv');
  var api = window.lipbenchViewer = { ready: false, error: '', frame: 0, sequence: 0, playing: false, webgl: false, decoded: false };
  var stage = root.querySelector('.lbv-stage'), labels = root.querySelector('.lbv-labels');
  var slider = root.querySelector('.lbv-slider'), counter = root.querySelector('.lbv-frame');
  var button = root.querySelector('.lbv-play'), errBox = root.querySelector('.lbv-err');
  var legend = root.querySelector('.lbv-legend'), audioNote = root.querySelector('.lbv-audio');
  var plotBox = root.querySelector('.lbv-plot'), select = root.querySelector('.lbv-seq');
  var meta = JSON.parse(document.getElementById('lbv-meta').textContent);
  var seqs = meta.sequences;
  var PALETTE = ['#1f77b4', '#ff7f0e', '#2ca02c', '#9467bd', '#8c564b', '#e377c2', '#17becf', '#bcbd22', '#7f7f7f'];
  var NEUTRAL = [0.80, 0.72, 0.66];
  var RAMP = [[0.19, 0.07, 0.23], [0.11, 0.64, 0.89], [0.40, 0.91, 0.35], [0.98, 0.75, 0.20], [0.80, 0.10, 0.05]];
  var cur = null, faces = null, three = null, audio = null, cursor = null;
  var frame = 0, playing = false, clock0 = 0, frame0 = 0, loading = 0;

  function message(text) {
    stage.innerHTML = '';
    var p = document.createElement('p');
    p.className = 'lbv-msg';
    p.textContent = text;
    stage.appendChild(p);
  }
  function text(id) { return document.getElementById(id).textContent.replace(/\s+/g, ''); }
  function bytes(id) {
    var s = atob(text(id)), u = new Uint8Array(s.length);
    for (var i = 0; i < s.length; i++) u[i] = s.charCodeAt(i);
    return u;
  }
  function inflate(u) {
    var stream = new Blob([u]).stream().pipeThrough(new DecompressionStream('deflate'));
    return new Response(stream).arrayBuffer().then(function (b) { return new Uint8Array(b); });
  }
  function hasWebGL() {
    try {
      var c = document.createElement('canvas');
      return !!(window.WebGLRenderingContext && (c.getContext('webgl') || c.getContext('experimental-webgl')));
    } catch (e) { return false; }
  }
  var canDecode = typeof DecompressionStream === 'function';
  api.webgl = hasWebGL() && typeof THREE === 'object' && typeof THREE.OrbitControls === 'function';

  function decode(i) {
    var s = seqs[i];
    return inflate(bytes('lbv-blob-' + i)).then(function (raw) {
      var V = s.vertices, T = s.frames, n = T * V * 3, W = V * 3;
      var ref = new Float32Array(raw.buffer.slice(0, V * 12)), off = V * 12, tracks = [];
      for (var k = 0; k < s.names.length; k++) {
        var lo = raw.subarray(off, off + n), hi = raw.subarray(off + n, off + 2 * n);
        off += 2 * n;
        var pos = new Float32Array(n), q = new Int16Array(W);
        for (var t = 0; t < T; t++) {
          var b = t * W;
          for (var j = 0; j < W; j++) {
            q[j] = q[j] + (lo[b + j] | (hi[b + j] << 8));  // Int16Array wraps: the differences are mod 2^16
            pos[b + j] = ref[j] + q[j] * s.step;
          }
        }
        tracks.push(pos);
      }
      var errs = [], sample = [];
      for (k = 1; k < tracks.length; k++) {
        var e = new Float32Array(T * V), g = tracks[0], p = tracks[k];
        for (var v = 0; v < T * V; v++) {
          var dx = p[3 * v] - g[3 * v], dy = p[3 * v + 1] - g[3 * v + 1], dz = p[3 * v + 2] - g[3 * v + 2];
          e[v] = 1000 * Math.sqrt(dx * dx + dy * dy + dz * dz);
        }
        var stride = Math.max(1, Math.floor(T * V / 20000));
        for (v = 0; v < T * V; v += stride) sample.push(e[v]);
        errs.push(e);
      }
      sample.sort(function (a, c) { return a - c; });
      var top = sample.length ? sample[Math.min(sample.length - 1, Math.floor(0.99 * sample.length))] : 0;
      return { tracks: tracks, errs: errs, errMax: top > 0 ? top : 1 };
    });
  }

  function ramp(x) {
    x = Math.max(0, Math.min(1, x)) * (RAMP.length - 1);
    var i = Math.min(RAMP.length - 2, Math.floor(x)), f = x - i, a = RAMP[i], b = RAMP[i + 1];
    return [a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f, a[2] + (b[2] - a[2]) * f];
  }

  function setupScene(s) {
    var N = s.names.length, V = s.vertices;
    var width = Math.max(320, Math.min(stage.clientWidth || 960, 1300));
    var pw = Math.floor(width / N), ph = Math.round(Math.min(pw * 1.15, 440));
    if (!three) {
      stage.innerHTML = '';
      var renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
      renderer.setPixelRatio(1);
      renderer.setClearColor(0xffffff, 1);
      renderer.setScissorTest(true);
      stage.appendChild(renderer.domElement);
      var camera = new THREE.PerspectiveCamera(28, 1, 0.001, 100);
      var controls = new THREE.OrbitControls(camera, renderer.domElement);
      controls.addEventListener('change', render);
      three = { renderer: renderer, camera: camera, controls: controls, scenes: [], meshes: [], lights: [] };
    }
    three.pw = pw; three.ph = ph;
    three.renderer.setSize(pw * N, ph);
    three.camera.aspect = pw / ph;
    three.camera.updateProjectionMatrix();
    three.meshes.forEach(function (m) { m.geometry.dispose(); m.material.dispose(); });
    three.scenes = []; three.meshes = []; three.lights = [];
    labels.innerHTML = '';
    var ref = cur.tracks[0].subarray(0, V * 3);
    var lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (var v = 0; v < V; v++)
      for (var c = 0; c < 3; c++) { lo[c] = Math.min(lo[c], ref[3 * v + c]); hi[c] = Math.max(hi[c], ref[3 * v + c]); }
    var centre = new THREE.Vector3((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2);
    var size = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) || 1;
    for (var k = 0; k < N; k++) {
      var scene = new THREE.Scene();
      var geometry = new THREE.BufferGeometry();
      geometry.setIndex(new THREE.BufferAttribute(faces, 1));
      geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(V * 3), 3));
      geometry.setAttribute('color', new THREE.BufferAttribute(new Float32Array(V * 3), 3));
      var material = new THREE.MeshLambertMaterial({ vertexColors: THREE.VertexColors, side: THREE.DoubleSide });
      var mesh = new THREE.Mesh(geometry, material);
      scene.add(mesh);
      scene.add(new THREE.AmbientLight(0xffffff, 0.45));
      var light = new THREE.DirectionalLight(0xffffff, 0.75);
      scene.add(light);
      scene.add(light.target);
      three.scenes.push(scene); three.meshes.push(mesh); three.lights.push(light);
      var label = document.createElement('div');
      label.style.width = pw + 'px';
      label.textContent = s.names[k];
      labels.appendChild(label);
    }
    three.camera.position.set(centre.x, centre.y, centre.z + 2.6 * size);
    three.camera.near = size / 100; three.camera.far = size * 100;
    three.camera.updateProjectionMatrix();
    three.controls.target.copy(centre);
    three.controls.update();
  }

  function paint(f) {
    var s = seqs[api.sequence], V = s.vertices;
    for (var k = 0; k < three.meshes.length; k++) {
      var g = three.meshes[k].geometry, pos = g.getAttribute('position'), col = g.getAttribute('color');
      pos.array.set(cur.tracks[k].subarray(f * V * 3, (f + 1) * V * 3));
      pos.needsUpdate = true;
      g.computeVertexNormals();
      for (var v = 0; v < V; v++) {
        var rgb = (errBox.checked && k > 0) ? ramp(cur.errs[k - 1][f * V + v] / cur.errMax) : NEUTRAL;
        col.array[3 * v] = rgb[0]; col.array[3 * v + 1] = rgb[1]; col.array[3 * v + 2] = rgb[2];
      }
      col.needsUpdate = true;
    }
    render();
  }

  function render() {
    if (!three || !three.scenes.length) return;
    var r = three.renderer, cam = three.camera;
    for (var k = 0; k < three.scenes.length; k++) {
      three.lights[k].position.copy(cam.position);
      three.lights[k].target.position.copy(three.controls.target);
      three.lights[k].target.updateMatrixWorld();
      r.setViewport(k * three.pw, 0, three.pw, three.ph);
      r.setScissor(k * three.pw, 0, three.pw, three.ph);
      r.render(three.scenes[k], cam);
    }
  }

  function setFrame(f) {
    var s = seqs[api.sequence];
    f = Math.max(0, Math.min(s.frames - 1, Math.round(f)));
    frame = f; api.frame = f;
    slider.value = String(f);
    counter.textContent = 'frame ' + (f + 1) + ' / ' + s.frames + ' (' + (f / s.fps).toFixed(2) + ' s)';
    counter.setAttribute('data-frame', String(f));
    if (cursor) {
      var x = cursor.X(f / s.fps);
      cursor.line.setAttribute('x1', x); cursor.line.setAttribute('x2', x);
    }
    if (three && cur) paint(f);
  }

  function seek(f) {
    setFrame(f);
    if (playing) {
      clock0 = performance.now(); frame0 = frame;
      if (audio) { try { audio.currentTime = frame / seqs[api.sequence].fps; } catch (e) { /* not seekable yet */ } }
    }
  }

  function play() {
    if (playing || !api.ready) return;
    var s = seqs[api.sequence];
    if (frame >= s.frames - 1) setFrame(0);
    playing = true; api.playing = true;
    button.textContent = '\u275a\u275a pause';
    clock0 = performance.now(); frame0 = frame;
    if (audio) {
      try { audio.currentTime = frame / s.fps; } catch (e) { /* not seekable yet */ }
      var pr = audio.play();
      if (pr && pr.catch) pr.catch(function () { audioNote.textContent = 'The browser did not start the audio: playing silently.'; });
    }
    requestAnimationFrame(tick);
  }

  function pause() {
    playing = false; api.playing = false;
    button.textContent = '\u25b6 play';
    if (audio) audio.pause();
  }

  function tick() {
    if (!playing) return;
    var s = seqs[api.sequence];
    var t = frame0 / s.fps + (performance.now() - clock0) / 1000;
    if (audio && !audio.paused && audio.currentTime > 0 && Math.abs(audio.currentTime - t) < 0.25) t = audio.currentTime;
    var f = Math.floor(t * s.fps + 1e-6);
    if (f >= s.frames) { setFrame(s.frames - 1); pause(); return; }
    if (f !== frame) setFrame(f);
    requestAnimationFrame(tick);
  }

  function niceStep(range, most) {
    var steps = [0.05, 0.1, 0.2, 0.25, 0.5, 1, 2, 2.5, 5, 10, 20, 50, 100];
    for (var i = 0; i < steps.length; i++) if (range / steps[i] <= most) return steps[i];
    return steps[steps.length - 1];
  }

  function el(name, attrs, parent) {
    var e = document.createElementNS('http://www.w3.org/2000/svg', name);
    for (var a in attrs) e.setAttribute(a, attrs[a]);
    if (parent) parent.appendChild(e);
    return e;
  }

  function drawPlot(s) {
    plotBox.innerHTML = '';
    cursor = null;
    if (!s.lip_gt.length) {
      var p = document.createElement('p');
      p.className = 'note';
      p.textContent = s.curve_note || 'No lip-distance curve for this sequence.';
      plotBox.appendChild(p);
      return;
    }
    var curves = [{ name: 'ground truth', y: s.lip_gt, c: '#d62728' }];
    s.lip_methods.forEach(function (y, k) { curves.push({ name: s.names[k + 1], y: y, c: PALETTE[k % PALETTE.length] }); });
    var n = 0, ymin = Infinity, ymax = -Infinity;
    curves.forEach(function (c) {
      n = Math.max(n, c.y.length);
      c.y.forEach(function (v) { ymin = Math.min(ymin, v); ymax = Math.max(ymax, v); });
    });
    var W = Math.max(420, Math.min(plotBox.clientWidth || 960, 1300)), H = 230, L = 58, R = 14, T = 14, B = 38;
    var tmax = Math.max(n - 1, 1) / s.fps;
    if (!(ymax > ymin)) { ymax = ymin + 1; }
    var pad = 0.05 * (ymax - ymin); ymin -= pad; ymax += pad;
    function X(t) { return L + (W - L - R) * t / tmax; }
    function Y(v) { return T + (H - T - B) * (ymax - v) / (ymax - ymin); }
    var svg = el('svg', { width: W, height: H, viewBox: '0 0 ' + W + ' ' + H, 'class': 'lbv-curve' }, plotBox);
    el('line', { x1: L, y1: H - B, x2: W - R, y2: H - B, stroke: '#444' }, svg);
    el('line', { x1: L, y1: T, x2: L, y2: H - B, stroke: '#444' }, svg);
    var xs = niceStep(tmax, 10);
    for (var t = 0; t <= tmax + 1e-9; t += xs) {
      var tt = Math.round(t / xs) * xs;
      el('line', { x1: X(tt), y1: H - B, x2: X(tt), y2: H - B + 5, stroke: '#444', 'class': 'lbv-xtick', 'data-t': tt.toFixed(4) }, svg);
      var lab = el('text', { x: X(tt), y: H - B + 18, 'text-anchor': 'middle', 'font-size': 11 }, svg);
      lab.textContent = String(+tt.toFixed(2));
    }
    var ys = niceStep(ymax - ymin, 6);
    for (var y = Math.ceil(ymin / ys) * ys; y <= ymax; y += ys) {
      el('line', { x1: L - 5, y1: Y(y), x2: L, y2: Y(y), stroke: '#444' }, svg);
      el('line', { x1: L, y1: Y(y), x2: W - R, y2: Y(y), stroke: '#eee' }, svg);
      var yl = el('text', { x: L - 8, y: Y(y) + 4, 'text-anchor': 'end', 'font-size': 11 }, svg);
      yl.textContent = String(+y.toFixed(2));
    }
    var xl = el('text', { x: (L + W - R) / 2, y: H - 4, 'text-anchor': 'middle', 'font-size': 12 }, svg);
    xl.textContent = 'time (s): click to go to a frame';
    var yt = el('text', { x: 14, y: (T + H - B) / 2, 'text-anchor': 'middle', 'font-size': 12, transform: 'rotate(-90 14 ' + (T + H - B) / 2 + ')' }, svg);
    yt.textContent = 'lip distance (mm)';
    curves.forEach(function (c, k) {
      var pts = c.y.map(function (v, i) { return X(i / s.fps).toFixed(1) + ',' + Y(v).toFixed(1); }).join(' ');
      el('polyline', { points: pts, fill: 'none', stroke: c.c, 'stroke-width': k ? 1.6 : 2.2 }, svg);
      var lg = el('text', { x: W - R - 6, y: T + 14 + 14 * k, 'text-anchor': 'end', 'font-size': 11, fill: c.c }, svg);
      lg.textContent = c.name;
    });
    var line = el('line', { x1: X(0), y1: T, x2: X(0), y2: H - B, stroke: '#000', 'stroke-width': 1.5, 'class': 'lbv-cursor' }, svg);
    cursor = { line: line, X: X };
    svg.addEventListener('click', function (ev) {
      var r = svg.getBoundingClientRect();
      var x = (ev.clientX - r.left) * W / r.width;
      seek(Math.round((x - L) / (W - L - R) * tmax * s.fps));
    });
  }

  function load(i) {
    pause();
    var token = ++loading;
    var s = seqs[i];
    api.sequence = i; api.ready = false; api.decoded = false; cur = null;
    if (audio) audio.pause();
    audio = s.audio ? new Audio('data:audio/wav;base64,' + text('lbv-wav-' + i)) : null;
    audioNote.textContent = s.audio ? '' : 'No audio for this sentence' + (s.audio_note ? ' (' + s.audio_note + ')' : '') + ': the viewer plays silently.';
    slider.max = String(s.frames - 1);
    drawPlot(s);
    setFrame(0);
    if (!canDecode) {
      message('This browser cannot inflate the viewer\'s data (no DecompressionStream): the 3D view is not shown. The plot and the audio still work.');
      api.ready = true;
      return Promise.resolve();
    }
    return decode(i).then(function (d) {
      if (token !== loading) return;
      cur = d; api.decoded = true;
      legend.innerHTML = '';
      var a = document.createElement('span'); a.textContent = '0';
      var r = document.createElement('span'); r.className = 'lbv-ramp';
      var b = document.createElement('span'); b.textContent = d.errMax.toFixed(2) + ' mm';
      legend.appendChild(a); legend.appendChild(r); legend.appendChild(b);
      legend.title = 'per-vertex L2 error of each prediction against the ground truth; the top of the scale is the 99th percentile over the sequence';
      if (api.webgl) {
        try { setupScene(s); } catch (e) {
          three = null; api.webgl = false;
          message('WebGL is not available here (' + e.message + '): the 3D view is not shown. The plot and the audio still work.');
        }
      }
      api.ready = true;
      setFrame(0);
    });
  }

  seqs.forEach(function (s, i) {
    var o = document.createElement('option');
    o.value = String(i);
    o.textContent = s.id + (s.subject ? ' (' + s.subject + ')' : '');
    select.appendChild(o);
  });
  select.addEventListener('change', function () { load(+select.value); });
  button.addEventListener('click', function () { if (playing) pause(); else play(); });
  slider.addEventListener('input', function () { seek(+slider.value); });
  errBox.addEventListener('change', function () { if (three && cur) paint(frame); });
  api.play = play; api.pause = pause; api.seek = seek; api.load = load;
  api.meta = meta;
  api.vertices = function (track, f) {
    var s = seqs[api.sequence], n = s.vertices * 3;
    return Array.prototype.slice.call(cur.tracks[track].subarray(f * n, (f + 1) * n));
  };
  api.panels = function () {
    if (!three) return [];
    var r = three.renderer.domElement.getBoundingClientRect(), out = [];
    for (var k = 0; k < three.scenes.length; k++) out.push({ x: r.left + k * three.pw, y: r.top, width: three.pw, height: three.ph });
    return out;
  };
  if (!api.webgl) message('WebGL is not available in this browser (or it is switched off), so the 3D view of the faces cannot be drawn. The controls, the lip-distance plot and the audio below still work.');
  try {
    faces = new Uint32Array(0);
    var done = canDecode ? inflate(bytes('lbv-faces')).then(function (u) { faces = new Uint32Array(u.buffer); }) : Promise.resolve();
    done.then(function () { return load(0); }).catch(function (e) {
      api.error = String(e && e.message || e);
      message('The viewer could not load its data: ' + api.error);
    });
  } catch (e) {
    api.error = String(e && e.message || e);
    message('The viewer could not start: ' + api.error);
  }
})();
)JS";

/// JSON inside a <script> element: "</" written "<\/" (the same JSON), so no "</script" ends it early.
std::string script_safe(std::string s) {
  for (size_t p = 0; (p = s.find("</", p)) != std::string::npos; p += 3) s.replace(p, 2, "<\\/");
  return s;
}

/// Base64 in lines of 4096 characters (the page's script drops the line breaks).
std::string base64_lines(const std::string& bytes) {
  const std::string b = base64(bytes);
  std::string o;
  o.reserve(b.size() + b.size() / 4096 + 2);
  for (size_t p = 0; p < b.size(); p += 4096) o += b.substr(p, 4096) + "\n";
  return o;
}

void notes_html(std::ostringstream& h, const std::vector<std::string>& notes) {
  for (const auto& n : notes) h << "<p class=\"note\">" << html_escape(n) << "</p>\n";
}

}  // namespace

std::string viewer_note_html(const std::vector<std::string>& notes) {
  std::ostringstream h;
  h << "<h2 id=\"viewer\">Viewer</h2>\n";
  notes_html(h, notes);
  return h.str();
}

std::string viewer_html(const std::vector<PackedViewerSequence>& seqs, const std::string& faces_blob,
                        const ViewerLibrary& lib, const std::vector<std::string>& notes) {
  if (seqs.empty()) return viewer_note_html(notes);
  std::ostringstream h;
  h << "<h2 id=\"viewer\">Viewer</h2>\n<style>" << kViewerCss << "</style>\n";
  h << "<p class=\"note\">Ground truth and each method's prediction, side by side, in sync with the sentence's audio. "
       "Drag to rotate (one camera for all panels), scroll to zoom, right-drag to pan; click the lip-distance plot to go "
       "to a frame. Drawn with three.js r"
    << html_escape(lib.revision) << " (MIT licence), inlined.</p>\n";
  notes_html(h, notes);
  h << "<div id=\"lbv\" class=\"lbv\">\n<div class=\"lbv-bar\"><label>sequence <select class=\"lbv-seq\"></select></label>"
       "<button class=\"lbv-play\" type=\"button\">\u25b6 play</button>"
       "<input class=\"lbv-slider\" type=\"range\" min=\"0\" max=\"0\" value=\"0\" step=\"1\" aria-label=\"frame\">"
       "<span class=\"lbv-frame\" data-frame=\"0\">frame 1 / 1</span>"
       "<label><input class=\"lbv-err\" type=\"checkbox\"> error colours on the predictions</label>"
       "<span class=\"lbv-legend\"></span></div>\n"
       "<div class=\"lbv-labels\"></div>\n<div class=\"lbv-stage\"><p class=\"lbv-msg\">The viewer needs JavaScript; "
       "loading\u2026</p></div>\n<p class=\"lbv-audio note\"></p>\n<div class=\"lbv-plot\"></div>\n</div>\n";
  h << "<script type=\"application/json\" id=\"lbv-meta\">{\"sequences\":[";
  for (size_t i = 0; i < seqs.size(); ++i) h << (i ? "," : "") << script_safe(seqs[i].meta_json);
  h << "]}</script>\n";
  h << "<script type=\"application/octet-stream\" id=\"lbv-faces\">\n" << base64_lines(faces_blob) << "</script>\n";
  for (size_t i = 0; i < seqs.size(); ++i) {
    h << "<script type=\"application/octet-stream\" id=\"lbv-blob-" << i << "\">\n" << base64_lines(seqs[i].blob) << "</script>\n";
    if (!seqs[i].wav.empty())
      h << "<script type=\"application/octet-stream\" id=\"lbv-wav-" << i << "\">\n" << base64_lines(seqs[i].wav) << "</script>\n";
  }
  h << "<script>\n" << lib.three_js << "\n</script>\n<script>\n" << lib.orbit_controls_js << "\n</script>\n";
  h << "<script>\n" << kViewerJs << "</script>\n";
  return h.str();
}

}  // namespace lipbench::reports
