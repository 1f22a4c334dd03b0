// the page of `cargotwin serve`: draws the state the twin streams (server-sent events) and sends
// the controls as JSON. Everything it shows comes from /api/events; it keeps no state of its own
// beyond the last snapshot and the updates after it.
'use strict';

const $ = (id) => document.getElementById(id);
const SVG = 'http://www.w3.org/2000/svg';
const view = { state: null, layout: null, messages: [], sonar: [], actors: new Set(), ids: new Set() };
const MAX_MESSAGES = 2000, SONAR_WINDOW_S = 60;

function el(tag, attrs, text) {
  const e = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}
function td(text) { const c = document.createElement('td'); c.textContent = text; return c; }

// --- the plan --------------------------------------------------------------------------------
const PX = 64;  // px per cell in the SVG's own units
function drawPlan() {
  const L = view.layout, s = view.state, svg = $('plan');
  if (!L || !s) return;
  svg.setAttribute('viewBox', `0 0 ${L.cols * PX} ${L.rows * PX}`);
  svg.replaceChildren();
  const slotAt = {};
  for (const d of L.slots) slotAt[d.cell.join(',')] = d.name;
  const live = {};
  for (const x of s.slots) live[x.name] = x;
  for (let y = 0; y < L.rows; y++) {
    const row = L.map[y].replace(/[ ,]/g, '');
    for (let x = 0; x < L.cols; x++) {
      const name = slotAt[`${x},${y}`];
      let fill = row[x] === 'X' ? '#6b6f7a' : '#ffffff';
      if (name) fill = { free: '#d8f0d8', reserved: '#ffe6a8', occupied: '#9cc3ff', full: '#bbbbbb' }[live[name]?.status] || '#ddd';
      if (x === L.ioport.cell[0] && y === L.ioport.cell[1]) fill = '#ffd180';
      svg.append(el('rect', { x: x * PX, y: y * PX, width: PX, height: PX, fill, stroke: '#ccc' }));
      if (name) {
        const g = el('g', { 'data-slot': name, 'data-status': live[name]?.status || '' });
        g.append(el('text', { x: x * PX + PX / 2, y: y * PX + 15, 'text-anchor': 'middle', 'font-size': 12, 'font-weight': 'bold' }, name));
        const sl = live[name];
        if (sl && sl.pid != null) {
          g.append(el('text', { x: x * PX + PX / 2, y: y * PX + 50, 'text-anchor': 'middle', 'font-size': 11 }, `PID ${sl.pid}`));
          g.append(el('text', { x: x * PX + PX / 2, y: y * PX + 61, 'text-anchor': 'middle', 'font-size': 10 }, `${sl.weight_kg} kg`));
        } else if (sl) {
          g.append(el('text', { x: x * PX + PX / 2, y: y * PX + 40, 'text-anchor': 'middle', 'font-size': 11 }, sl.status));
        }
        svg.append(g);
      }
      if (x === L.ioport.cell[0] && y === L.ioport.cell[1])
        svg.append(el('text', { x: x * PX + PX / 2, y: y * PX + 56, 'text-anchor': 'middle', 'font-size': 11 }, 'IOPort'));
      if (x === L.home[0] && y === L.home[1])
        svg.append(el('text', { x: x * PX + 4, y: y * PX + 12, 'font-size': 10, fill: '#888' }, 'HOME'));
    }
  }
  const k = PX / L.cell_m;  // metres -> SVG units
  for (const c of s.containers) {
    const g = el('g', { 'data-container': c.pid, 'data-where': c.where });
    // a container: a crate where it really is (in a slot the slot's text names it)
    g.append(el('rect', { x: c.x_m * k - 8, y: c.y_m * k - 8, width: 16, height: 16, fill: '#a1662f', stroke: '#5d3a17' }));
    if (c.where !== 'slot') g.append(el('text', { x: c.x_m * k + 11, y: c.y_m * k + 4, 'font-size': 10 }, c.pid));
    svg.append(g);
  }
  const r = s.robot, rx = r.x_m * k, ry = r.y_m * k, a = (r.yaw_deg * Math.PI) / 180;
  const robot = el('g', { id: 'robot' });
  robot.append(el('circle', { cx: rx, cy: ry, r: PX * 0.3, fill: 'rgba(40,90,220,0.35)', stroke: '#2850dc', 'stroke-width': 2 }));
  robot.append(el('line', { x1: rx, y1: ry, x2: rx + Math.cos(a) * PX * 0.42, y2: ry + Math.sin(a) * PX * 0.42, stroke: '#2850dc', 'stroke-width': 4 }));
  svg.append(robot);
}

// --- the numbers -----------------------------------------------------------------------------
function drawState() {
  const s = view.state;
  if (!s) return;
  $('simtime').textContent = s.t.toFixed(1);
  $('lag').hidden = !s.lagging;
  for (const b of document.querySelectorAll('[data-speed]')) b.classList.toggle('active', Number(b.dataset.speed) === s.speed);
  $('load').textContent = s.load_kg;
  $('maxload').textContent = s.max_load_kg;
  $('loadbar').style.width = `${Math.min(100, (100 * s.load_kg) / s.max_load_kg)}%`;
  $('led').dataset.state = s.led;
  $('led').textContent = s.led;
  const r = s.robot;
  $('robotinfo').textContent = `robot at (${r.x_m.toFixed(2)}, ${r.y_m.toFixed(2)}) m, cell (${r.cell.join(', ')}), heading ${r.yaw_deg.toFixed(0)}°, ` +
    `${r.speed_mps.toFixed(2)} m/s — ${r.task || 'idle'}` + (s.ended ? ' — the run has ended (reset to start again)' : '');
  const tb = $('slots').tBodies[0];
  tb.replaceChildren(...s.slots.map((x) => {
    const tr = document.createElement('tr');
    tr.dataset.slot = x.name;
    tr.dataset.status = x.status;
    tr.append(td(x.name), td(x.status), td(x.pid ?? '–'), td(x.weight_kg ?? '–'));
    return tr;
  }));
  const rq = $('requests').tBodies[0];
  rq.replaceChildren(...s.requests.slice().reverse().map((q) => {
    const tr = document.createElement('tr');
    tr.dataset.outcome = q.outcome;
    tr.append(td(q.seq), td(q.pid), td(q.outcome), td(q.reason || ''), td(q.slot || ''));
    return tr;
  }));
  const warn = [...s.violations.map((v) => `invariant at t=${v.t}: ${v.what}`), ...s.warnings];
  $('warnings').textContent = warn.slice(-5).join(' · ');
  $('sonarnow').textContent = s.sonar.valid ? s.sonar.cm.toFixed(1) : 'no reading';
  $('dfree').textContent = s.sonar.dfree_cm;
  drawPlan();
  drawSonar();
}

// --- the sonar chart -------------------------------------------------------------------------
function drawSonar() {
  const cv = $('sonar'), g = cv.getContext('2d'), s = view.state;
  if (!s) return;
  const W = cv.width, H = cv.height, dfree = s.sonar.dfree_cm, top = dfree * 1.6, t1 = s.t, t0 = t1 - SONAR_WINDOW_S;
  const X = (t) => ((t - t0) / SONAR_WINDOW_S) * (W - 40) + 36, Y = (cm) => H - 16 - (Math.min(cm, top) / top) * (H - 26);
  g.clearRect(0, 0, W, H);
  g.font = '11px sans-serif';
  for (const [v, name, col] of [[dfree, 'DFREE', '#c62828'], [dfree / 2, 'DFREE/2', '#ef6c00']]) {
    g.strokeStyle = col; g.setLineDash([6, 4]); g.beginPath(); g.moveTo(36, Y(v)); g.lineTo(W, Y(v)); g.stroke();
    g.fillStyle = col; g.fillText(name, 2, Y(v) + 4);
  }
  g.setLineDash([]);
  g.fillStyle = '#666';
  g.fillText(`${t0 < 0 ? 0 : t0.toFixed(0)} s`, 36, H - 2);
  g.fillText(`${t1.toFixed(0)} s`, W - 40, H - 2);
  g.strokeStyle = '#1d4ed8'; g.lineWidth = 1.5; g.beginPath();
  let pen = false;
  for (const [t, cm] of view.sonar) {
    if (t < t0) continue;
    if (cm < 0) { pen = false; continue; }  // no reading (silent sonar)
    if (pen) g.lineTo(X(t), Y(cm)); else g.moveTo(X(t), Y(cm));
    pen = true;
  }
  g.stroke(); g.lineWidth = 1;
}

// --- the log ---------------------------------------------------------------------------------
function logRow(m) {
  const tr = document.createElement('tr');
  tr.dataset.id = m.id; tr.dataset.from = m.from; tr.dataset.to = m.to;
  tr.title = m.qak;
  tr.append(td(m.t.toFixed(2)), td(m.id), td(m.type), td(`${m.from} → ${m.to}`), td(m.payload));
  return tr;
}
function matches(m) {
  const actor = $('f-actor').value, id = $('f-id').value.trim();
  return (!actor || m.from === actor || m.to === actor) && (!id || m.id === id);
}
function addMessages(ms, replace) {
  if (replace) view.messages = [];
  view.messages.push(...ms);
  if (view.messages.length > MAX_MESSAGES) view.messages.splice(0, view.messages.length - MAX_MESSAGES);
  for (const m of ms) {
    for (const a of [m.from, m.to]) if (a !== 'none' && !view.actors.has(a)) {
      view.actors.add(a);
      const o = document.createElement('option'); o.value = a; o.textContent = a; $('f-actor').append(o);
    }
    if (!view.ids.has(m.id)) { view.ids.add(m.id); const o = document.createElement('option'); o.value = m.id; $('ids').append(o); }
  }
  drawLog();
}
function drawLog() {
  const shown = view.messages.filter(matches);
  $('log').tBodies[0].replaceChildren(...shown.slice(-300).reverse().map(logRow));
  $('logcount').textContent = `${shown.length} of ${view.messages.length} messages`;
}
$('f-actor').addEventListener('change', drawLog);
$('f-id').addEventListener('input', drawLog);

// --- the stream ------------------------------------------------------------------------------
function connect() {
  const es = new EventSource('/api/events');
  es.addEventListener('snapshot', (e) => {
    const s = JSON.parse(e.data);
    view.layout = s.layout;
    view.sonar = s.sonar_samples;
    $('scenario').textContent = s.scenario;
    view.state = s;
    addMessages(s.messages, true);
    drawState();
    $('conn').dataset.state = 'live'; $('conn').textContent = 'live';
  });
  es.addEventListener('update', (e) => {
    const u = JSON.parse(e.data);
    view.sonar.push(...u.sonar_samples);
    const cut = u.t - SONAR_WINDOW_S - 1;
    while (view.sonar.length && view.sonar[0][0] < cut) view.sonar.shift();
    view.state = u;
    if (u.messages.length) addMessages(u.messages, false);
    drawState();
    $('conn').dataset.state = 'live'; $('conn').textContent = 'live';
  });
  es.onerror = () => { $('conn').dataset.state = 'lost'; $('conn').textContent = 'reconnecting…'; };
}

// --- the controls ----------------------------------------------------------------------------
function say(kind, text) { const s = $('status'); s.dataset.kind = kind; s.textContent = text; }
async function post(path, body) {
  try {
    const r = await fetch(path, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body) });
    const j = await r.json();
    if (!r.ok) say('error', `refused: ${j.error}${j.where ? ` (at ${j.where})` : ''}${j.allowed ? ` — allowed: ${j.allowed}` : ''}`);
    else say('ok', `sent: ${JSON.stringify(body)}`);
    return r.ok;
  } catch (err) {
    say('error', `not sent: ${err}`);
    return false;
  }
}
const num = (v) => (v === '' ? undefined : Number(v));
function actionOf(form) {
  const f = Object.fromEntries(new FormData(form).entries());
  const a = { do: form.dataset.do };
  switch (a.do) {
    case 'create_product': a.product = { productId: num(f.productId), name: f.name, weight: num(f.weight) }; break;
    case 'request_load': a.pid = num(f.pid); break;
    case 'deliver_container': if (f.pid !== '') a.pid = num(f.pid); break;
    case 'sonar_fault': a.mode = f.mode; a.duration_s = num(f.duration_s); if (f.sigma_cm !== '') a.sigma_cm = num(f.sigma_cm); break;
    case 'block_cell': a.cell = [num(f.x), num(f.y)]; if (f.duration_s !== '') a.duration_s = num(f.duration_s); break;
    case 'wheel_slip': a.wheel = f.wheel; a.friction = num(f.friction); a.duration_s = num(f.duration_s); break;
  }
  return a;
}
for (const form of document.querySelectorAll('form[data-do]')) {
  form.noValidate = true;  // the twin validates; its answer says what is wrong
  form.addEventListener('submit', (e) => { e.preventDefault(); post('/api/action', actionOf(form)); });
}
for (const b of document.querySelectorAll('[data-speed]')) b.addEventListener('click', () => post('/api/speed', { speed: Number(b.dataset.speed) }));
$('reset').addEventListener('click', () => post('/api/reset', {}));

// --- the camera: a fresh JPEG a few times a second -------------------------------------------
let cameraUrl = null;
async function camera() {
  try {
    const r = await fetch('/api/camera.jpg', { cache: 'no-store' });
    if (r.ok) {
      const url = URL.createObjectURL(await r.blob());
      $('camera').src = url;
      if (cameraUrl) URL.revokeObjectURL(cameraUrl);
      cameraUrl = url;
      $('camerainfo').textContent = '';
    } else {
      $('camerainfo').textContent = (await r.json()).error;
    }
  } catch (err) { $('camerainfo').textContent = `camera: ${err}`; }
  setTimeout(camera, 250);
}

connect();
camera();
