// the what-if panel of `cargotwin serve`: "fork N what-ifs from now" (POST /api/whatif) forks
// headless copies of the live run that each fire a fault after a delay; their verdicts come from
// GET /api/whatif, asked every second while the page is open.
'use strict';
(() => {
  const $ = (id) => document.getElementById(id);
  const form = $('f-whatif');
  const n = (v) => Number(v);
  function actionOf(f) {
    switch (f.kind) {
      case 'motor_fault': return { do: 'motor_fault', wheel: f.wheel, torque_scale: n(f.param), duration_s: n(f.duration_s) };
      case 'wheel_slip': return { do: 'wheel_slip', wheel: f.wheel, friction: n(f.param), duration_s: n(f.duration_s) };
      case 'sonar_fault': return { do: 'sonar_fault', mode: 'out_of_range', duration_s: n(f.duration_s) };
      default: return { do: 'push_robot', impulse: [n(f.param), 0] };
    }
  }
  function say(kind, text) { const s = $('whatif-status'); s.dataset.kind = kind; s.textContent = text; }
  form.noValidate = true;  // the twin validates; its answer says what is wrong
  form.addEventListener('submit', async (e) => {
    e.preventDefault();
    const f = Object.fromEntries(new FormData(form).entries());
    const body = { action: actionOf(f), n: n(f.n), delay: [n(f.from), n(f.to)], horizon_s: n(f.horizon_s) };
    try {
      const r = await fetch('/api/whatif', { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body) });
      const j = await r.json();
      if (!r.ok) say('error', `refused: ${j.error}${j.where ? ` (at ${j.where})` : ''}${j.allowed ? ` — allowed: ${j.allowed}` : ''}`);
      else say('ok', `forking ${body.n} what-if(s) of ${body.action.do}`);
    } catch (err) { say('error', `not sent: ${err}`); }
    poll(true);
  });
  function td(text) { const c = document.createElement('td'); c.textContent = text; return c; }
  let timer = null;
  async function poll(once) {
    try {
      const r = await fetch('/api/whatif', { cache: 'no-store' });
      if (r.ok) {
        const j = await r.json();
        $('whatifs').tBodies[0].replaceChildren(...j.whatifs.slice().reverse().map((w) => {
          const tr = document.createElement('tr');
          tr.dataset.state = w.state;
          tr.dataset.batch = w.batch;
          const result = w.state === 'running' ? 'running…' : w.state;
          tr.append(td(`${w.batch}.${w.k}`), td(w.do), td(w.t_fault.toFixed(1)), td(result),
            td(w.state === 'running' ? '' : `${w.loaded ?? 0} loaded, ${w.violations ?? 0} violations${w.why ? ` — ${w.why}` : ''}`),
            td(w.state === 'running' ? '' : `${w.dir}/`));
          // the child's clip (clip.mp4, served by the twin), or why it has none
          const c = document.createElement('td');
          if (w.clip) {
            const a = document.createElement('a');
            a.href = w.clip;
            a.textContent = 'clip';
            a.target = '_blank';
            a.dataset.clip = '';
            c.append(a);
          } else if (w.clip_note) c.textContent = w.clip_note;
          tr.append(c);
          return tr;
        }));
        $('whatif-dir').textContent = j.out_dir;
      }
    } catch (err) { /* the next poll tries again */ }
    if (!once) timer = setTimeout(poll, 1000);
  }
  poll();
  void timer;
})();
