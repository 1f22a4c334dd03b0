// An independent WEnv client (npm ws): starts `cargotwin run SCENARIO --wenv` on free ports and
// replays what the course's basicrobot24 sends to WEnv, then hostile input. Checks every reply
// string, each move's length in simulated time (from GET /api/wenv/state), and the robot's physical
// pose. usage: node wenv_client.mjs CARGOTWIN SCENARIO OUTDIR plan|loaded
// Without the ws package it fails when CI is set, else it exits 77 (ctest: skipped).
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';

let WebSocket;
try {
  ({ default: WebSocket } = await import('ws'));
} catch (e) {
  console.error('wenv_client: the npm package "ws" is missing (run npm ci in the repository root)');
  process.exit(process.env.CI ? 1 : 77);
}

const [bin, scenario, outDir, mode = 'plan'] = process.argv.slice(2);
// one step of this many ms goes one cell (0.5 m), measured: docs/WENV.md
const STEP_CELL_EMPTY = 1010, STEP_CELL_LOADED = 1050;
const failures = [];
const check = (ok, what) => {
  console.log(`${ok ? '  ok  ' : '  FAIL'} ${what}`);
  if (!ok) failures.push(what);
};
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

fs.mkdirSync(outDir, { recursive: true });
const twin = spawn(bin, ['run', scenario, '--wenv', '--wenv-ws-port', '0', '--wenv-http-port', '0', '--out', outDir, '--quiet'], {
  stdio: ['ignore', 'pipe', 'inherit'],
});
let exited = null;
twin.on('exit', (code, sig) => (exited = { code, sig }));
const ports = await new Promise((resolve, reject) => {
  let buf = '';
  const t = setTimeout(() => reject(new Error('no endpoint line within 60 s')), 60000);
  twin.stdout.on('data', (d) => {
    buf += d;
    const m = buf.match(/ws:\/\/127\.0\.0\.1:(\d+)\/ and http:\/\/127\.0\.0\.1:(\d+)\//);
    if (m) {
      clearTimeout(t);
      resolve({ ws: +m[1], http: +m[2] });
    }
  });
});
console.log(`twin on ws ${ports.ws}, http ${ports.http}`);
const base = `http://127.0.0.1:${ports.http}`;
const state = async () => (await fetch(`${base}/api/wenv/state`)).json();
const post = async (body) => {
  const t0 = Date.now();
  const r = await fetch(`${base}/api/move`, { method: 'POST', body, headers: { 'Content-Type': 'application/json' } });
  return { text: await r.text(), ms: Date.now() - t0 };
};

class Client {
  constructor() {
    this.msgs = [];
    this.seen = 0;
    this.ws = new WebSocket(`ws://127.0.0.1:${ports.ws}/api/moves`);
    this.ws.on('message', (d) => {
      const s = d.toString();
      if (!s.startsWith('{"sonarName"')) this.msgs.push(s);
      else this.sonar = (this.sonar || 0) + 1;
    });
  }
  open() {
    return new Promise((res, rej) => {
      this.ws.once('open', res);
      this.ws.once('error', rej);
    });
  }
  send(o) {
    this.ws.send(typeof o === 'string' ? o : JSON.stringify(o));
  }
  // the next status (not a sonar message) after the ones already read
  async next(timeout = 15000) {
    const t0 = Date.now();
    while (this.msgs.length <= this.seen) {
      if (Date.now() - t0 > timeout) return null;
      await sleep(5);
    }
    return this.msgs[this.seen++];
  }
  skip() {
    this.seen = this.msgs.length;
  }
}

const rest = async (timeout = 5000) => {
  const t0 = Date.now();
  for (;;) {
    const s = await state();
    if (s.phase === 'idle' && s.robot.speed_m_s < 0.005) return s;
    if (Date.now() - t0 > timeout) return s;
    await sleep(50);
  }
};
const lastMove = async () => (await state()).moves.at(-1);
const cellErr = (r) => {
  const cx = (r.cell[0] + 0.5) * 0.5, cy = (r.cell[1] + 0.5) * 0.5;
  return Math.hypot(r.x_m - cx, r.y_m - cy);
};
const yawErr = (r) => {
  const d = r.yaw_deg - Math.round(r.yaw_deg / 90) * 90;
  return Math.abs(d);
};

const c = new Client();
await c.open();
for (let i = 0; i < 100 && (await state()).t < 0.5; ++i) await sleep(50);

// basicrobot24's step: the move, its end, then an alarm "10" (which has no answer of its own)
async function step(move, time, expect) {
  c.send({ robotmove: move, time });
  const got = await c.next();
  check(got === (expect ?? JSON.stringify({ endmove: 'true', move })), `${move} ${time}: ${got}`);
  c.send({ robotmove: 'alarm', time: '10' });
  return lastMove();
}

const figures = {};

if (mode === 'plan') {
  // 1. "wwlw" with the STEPTIME that makes one step one cell: the robot in the right cells
  console.log(`plan wwlw, STEPTIME ${STEP_CELL_EMPTY} (one cell a step), from HOME (0,0) facing down`);
  const cells = [[0, 1], [0, 2], [0, 2], [1, 2]];
  const plan = 'wwlw';
  for (let i = 0; i < plan.length; ++i) {
    const m = plan[i] === 'w' ? await step('moveForward', STEP_CELL_EMPTY) : await step('turnLeft', '300');
    const dur = m.t_end - m.t_start;
    if (plan[i] === 'w') check(Math.abs(dur - STEP_CELL_EMPTY / 1000) <= 0.05, `  its length ${dur.toFixed(3)} s of sim time (T ${STEP_CELL_EMPTY} ms +/- 50)`);
    else console.log(`        the turn took ${dur.toFixed(3)} s of sim time`);
    const s = await rest();
    const r = s.robot;
    check(r.cell[0] === cells[i][0] && r.cell[1] === cells[i][1],
      `  at rest in cell (${r.cell}) want (${cells[i]}): ${cellErr(r).toFixed(3)} m from its centre, heading ${r.yaw_deg} deg (${yawErr(r).toFixed(2)} off the axis)`);
    figures[`cell_step_${i}`] = { pos_err_m: +cellErr(r).toFixed(3), yaw_err_deg: +yawErr(r).toFixed(2) };
  }
  check((await state()).robot.heading === 'right', 'facing right after the left turn');

  // 2. basicrobot24's own STEPTIME 330 ("wwlw"), replayed as it sends it (no pause between steps)
  // facing up, so that 330 ms steps keep clear of the slot bays
  await step('turnLeft', '300');
  await rest();
  console.log('plan wwlw, STEPTIME 330 (basicrobot24 as it is), from (1,2) facing up');
  let p0 = (await state()).robot;
  const dists = [];
  for (const mv of 'wwlw') {
    const before = (await state()).robot;
    const m = mv === 'w' ? await step('moveForward', 330) : await step('turnLeft', '300');
    const dur = m.t_end - m.t_start;
    if (mv === 'w') check(Math.abs(dur - 0.33) <= 0.05, `  its length ${dur.toFixed(3)} s of sim time (T 330 ms +/- 50)`);
    else console.log(`        the turn took ${dur.toFixed(3)} s of sim time`);
    if (mv === 'l') await rest();
    if (mv === 'w') {
      const s = mv === 'w' ? await rest(1500) : null;
      dists.push(Math.hypot(s.robot.x_m - before.x_m, s.robot.y_m - before.y_m));
    }
  }
  const s2 = await rest();
  console.log(`        330 ms steps went ${dists.map((d) => d.toFixed(3)).join(', ')} m (empty robot)`);
  figures.step330_empty_m = dists.map((d) => +d.toFixed(3));
  for (const d of dists) check(d > 0.02 && d < 0.3, `  a 330 ms step went ${d.toFixed(3)} m: forward, less than a cell`);
  // three 330 ms steps are 0.42 m: "ww" leaves the robot in the cell above, the last w stays in it
  check(s2.robot.cell[0] === 1 && s2.robot.cell[1] === 1, `  in cell (1,1): (${s2.robot.cell}), ${s2.robot.x_m}, ${s2.robot.y_m}`);
  check(s2.robot.heading === 'left', `  facing left: ${s2.robot.heading}`);

  // 3. an alarm mid-move (a move until an alarm, time -1)
  c.send({ robotmove: 'moveForward', time: -1 });
  await sleep(600);
  c.send({ robotmove: 'alarm', time: '10' });
  let got = await c.next();
  check(got === '{"endmove":"false","move":"moveForward-interrupted"}', `alarm mid-move: ${got}`);
  let s = await rest(3000);
  check(s.phase === 'idle' && s.robot.speed_m_s < 0.005, `  the robot stopped (${s.robot.speed_m_s} m/s, ${s.phase})`);

  // 4. a move into a wall: the collision at contact with the wall's name, -collision at T
  c.send({ robotmove: 'moveForward', time: '3000' });
  got = await c.next();
  check(got === '{"collision":"moveForward","target":"wallLeft"}', `into the wall: ${got}`);
  got = await c.next();
  check(got === '{"endmove":"false","move":"moveForward-collision"}', `  then: ${got}`);
  let m = await lastMove();
  check(Math.abs(m.t_end - m.t_start - 3.0) <= 0.05, `  at T: ${(m.t_end - m.t_start).toFixed(3)} s of sim time`);
  s = await rest();
  console.log(`        against the wall at x = ${s.robot.x_m} m (the chassis' radius is 0.20 m)`);

  // 5. a WebSocket move during a move: notallowed (asynch), the running one halted
  c.send({ robotmove: 'moveBackward', time: 2000 });
  await sleep(300);
  c.send({ robotmove: 'turnRight', time: '300' });
  got = await c.next();
  check(got === '{"endmove":"false","move":"turnRight_notallowed (asynch)"}', `a move during a move: ${got}`);
  got = await c.next();
  check(got === '{"endmove":"false","move":"moveBackward-interrupted"}', `  and the running one: ${got}`);
  await rest();

  // 6. hostile input: the JSON error to the sender only
  const other = new Client();
  await other.open();
  await sleep(200);
  other.skip();
  c.skip();
  for (const bad of ['{nope', '{"robotmove":"fly","time":100}', '{"robotmove":"moveForward","time":-40}',
    '{"robotmove":"moveForward","time":1e12}', '{"robotmove":"moveForward"}', '[]']) {
    c.send(bad);
    got = await c.next();
    check(got === '{"endmove":"JSON error","move":"unknown"}', `bad ${bad}: ${got}`);
  }
  c.ws.send(Buffer.from([0, 1, 2, 255]), { binary: true });
  got = await c.next();
  check(got === '{"endmove":"JSON error","move":"unknown"}', `a binary frame: ${got}`);
  await sleep(200);
  check(other.msgs.length === other.seen, `  another client got none of them (${other.msgs.length - other.seen})`);
  // a flood of moves
  for (let i = 0; i < 300; ++i) c.send({ robotmove: 'moveForward', time: -1 });
  await sleep(400);
  c.send({ robotmove: 'alarm', time: '10' });
  s = await rest(4000);
  check(s.phase === 'idle' && s.move === null, `after a flood of 300 moves and an alarm: ${s.phase}, move ${s.move}`);
  check(s.robot.speed_m_s < 0.005, `  at rest (${s.robot.speed_m_s} m/s)`);
  c.skip();
  // a client that disconnects mid-move: its endless move does not run on
  other.send({ robotmove: 'moveBackward', time: -1 });
  await sleep(300);
  other.ws.terminate();
  s = await rest(3000);
  check(s.phase === 'idle' && s.move === null && s.robot.speed_m_s < 0.005, `a client gone mid-move: the robot stopped (${s.phase})`);
  check(c.msgs.slice(c.seen).includes('{"endmove":"false","move":"moveBackward-interrupted"}'), '  its move ended -interrupted');
  c.skip();

  // 7. HTTP: held until the move ends; notallowed during a move; the JSON error; halt
  let h = await post('{"robotmove":"moveForward","time":"300"}');
  check(h.text === '{"endmove":"true","move":"moveForward"}' && h.ms >= 290, `HTTP move: ${h.text} after ${h.ms} ms`);
  check((await c.next()) === '{"endmove":"true","move":"moveForward"}', '  also sent to the WebSocket clients');
  c.send({ robotmove: 'moveBackward', time: -1 });
  await sleep(300);
  h = await post('{"robotmove":"turnLeft","time":300}');
  check(h.text === '{"endmove":"notallowed","move":"turnLeft"}', `HTTP move during a move: ${h.text}`);
  h = await post('{bad');
  check(h.text === '{"endmove":"JSON error","move":"unknown"}', `HTTP bad JSON: ${h.text}`);
  h = await post('{"robotmove":"alarm","time":10}');
  check(h.text === '{"endmove":"true","move":"halt"}', `HTTP alarm: ${h.text}`);
  // the endless move may have reached a wall by then: its collision message comes first (the move
  // goes on pushing until the alarm, as WEnv's does), then the end
  let end = await c.next();
  if (end.startsWith('{"collision":"moveBackward"')) end = await c.next();
  check(end === '{"endmove":"false","move":"moveBackward-interrupted"}', `  the WebSocket move interrupted: ${end}`);
  h = await post('{"robotmove":"alarm","time":10}');
  check(h.text === '{"endmove":"true","move":"haltnoop"}', `HTTP alarm with nothing running: ${h.text}`);
  check(c.sonar > 0, `sonar messages came (${c.sonar})`);
} else {
  // the loaded robot: the environment clamped a 500 kg container aboard at the IOPort
  let s;
  for (let i = 0; i < 300; ++i) {
    s = await state();
    if (s.robot.carrying) break;
    await sleep(100);
  }
  check(s.robot.carrying, `the environment took the container aboard at the IOPort (t = ${s.t} s)`);
  // 330 ms steps loaded: forward, and back again
  await step('turnLeft', '300');  // from down: facing right
  await rest();
  const dists = [];
  for (const mv of ['moveForward', 'moveBackward', 'moveForward', 'moveBackward']) {
    const before = (await state()).robot;
    await step(mv, 330);
    const a = await rest(2000);
    dists.push(Math.hypot(a.robot.x_m - before.x_m, a.robot.y_m - before.y_m));
  }
  console.log(`        330 ms steps went ${dists.map((d) => d.toFixed(3)).join(', ')} m (500 kg aboard)`);
  figures.step330_loaded_m = dists.map((d) => +d.toFixed(3));
  for (const d of dists) check(d > 0.005 && d < 0.3, `  a loaded 330 ms step went ${d.toFixed(3)} m`);
  // to SLOT3's pose (1,3) facing right, one cell a step at the loaded STEPTIME: the environment sets it down
  for (const [mv, t, want] of [['moveForward', STEP_CELL_LOADED, [1, 4]], ['turnLeft', '300', [1, 4]],
    ['moveForward', STEP_CELL_LOADED, [1, 3]], ['turnRight', '300', [1, 3]]]) {
    await step(mv, t);
    const a = await rest();
    check(a.robot.cell[0] === want[0] && a.robot.cell[1] === want[1],
      `  ${mv}: cell (${a.robot.cell}) want (${want}), ${cellErr(a.robot).toFixed(3)} m from its centre, ${yawErr(a.robot).toFixed(2)} deg off the axis`);
  }
  s = await state();
  console.log(`        at SLOT3's pose: handling pose "${s.robot.handling_pose}"`);
  for (let i = 0; i < 150 && (s.robot.carrying || s.robot.gripper !== 'empty'); ++i) {
    await sleep(100);
    s = await state();
  }
  check(!s.robot.carrying && s.robot.gripper === 'empty', `the environment set the container down in SLOT3 (gripper ${s.robot.gripper})`);
}

console.log('figures ' + JSON.stringify(figures));
c.ws.close();
twin.kill('SIGINT');
for (let i = 0; i < 200 && !exited; ++i) await sleep(50);
check(exited !== null, `the twin ended after SIGINT (${JSON.stringify(exited)})`);
const events = fs.existsSync(path.join(outDir, 'events.jsonl')) ? fs.readFileSync(path.join(outDir, 'events.jsonl'), 'utf8') : '';
check(events.includes('"id":"wenv_command"') && events.includes('"id":"wenv_status"'), 'events.jsonl logs the commands and the statuses');
if (mode === 'plan') check(events.includes('"id":"wenv_error"'), 'events.jsonl logs the bad input');
if (mode === 'loaded') check(events.includes('"id":"auto_take"') && events.includes('"id":"auto_release"'), 'events.jsonl logs the take and the release');
if (!exited) twin.kill('SIGKILL');
console.log(failures.length ? `wenv_client: ${failures.length} FAILED` : 'wenv_client: all passed');
process.exit(failures.length ? 1 : 0);
