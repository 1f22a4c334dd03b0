// The end-to-end test of `cargotwin serve` in a real browser: Debian's chromium, headless, driven by
// playwright-core. It opens the page, registers a product, requests its load, delivers the
// container, watches the slot turn occupied, injects a sonar fault and sees the LED turn on, then
// off again when the sonar recovers; a page that joins late must see the same hold at once; it forks
// three what-ifs from the live moment and waits for their verdicts.
// usage: node tests/serve/e2e.mjs CARGOTWIN_BINARY SCENARIO OUT_DIR   (a screenshot lands in OUT_DIR)
import { spawn } from 'node:child_process';
import { mkdirSync } from 'node:fs';
import path from 'node:path';
import { chromium } from 'playwright-core';

const [bin, scenario, outDir] = process.argv.slice(2);
if (!bin || !scenario || !outDir) {
  console.error('usage: node tests/serve/e2e.mjs CARGOTWIN_BINARY SCENARIO OUT_DIR');
  process.exit(2);
}
mkdirSync(outDir, { recursive: true });
const deadline = setTimeout(() => { console.error('FAIL: the whole test took more than 240 s'); cleanup(1); }, 240_000);

let server, browser;
let passed = 0, failed = 0;
async function cleanup(code) {
  clearTimeout(deadline);
  try { if (browser) await browser.close(); } catch {}
  if (server && server.exitCode === null) server.kill('SIGTERM');
  process.exit(code);
}
function check(ok, what) {
  if (ok) { passed++; console.log(`ok   ${what}`); } else { failed++; console.log(`FAIL ${what}`); }
}
async function step(what, f) {
  try { await f(); check(true, what); } catch (e) {
    check(false, `${what}: ${e.message.split('\n')[0]}`);
    throw e;
  }
}

// the server on a free loopback port; it prints its address
server = spawn(bin, ['serve', scenario, '--port', '0', '--speed', '5'], { stdio: ['ignore', 'pipe', 'inherit'] });
const url = await new Promise((resolve, reject) => {
  let out = '';
  server.stdout.on('data', (d) => {
    out += d;
    const m = out.match(/on (http:\/\/127\.0\.0\.1:\d+\/)/);
    if (m) resolve(m[1]);
  });
  server.on('exit', (c) => reject(new Error(`cargotwin serve exited with ${c}: ${out}`)));
  setTimeout(() => reject(new Error(`no address printed in 30 s: ${out}`)), 30_000);
}).catch(async (e) => { console.error(`FAIL ${e.message}`); await cleanup(1); });
console.log(`server at ${url}`);

try {
  browser = await chromium.launch({ executablePath: '/usr/bin/chromium', headless: true, args: ['--no-sandbox', '--disable-dev-shm-usage'] });
  const page = await browser.newPage({ viewport: { width: 1500, height: 1100 } });
  const pageErrors = [];
  page.on('pageerror', (e) => pageErrors.push(e.message));
  // a refused request shows in the console as "Failed to load resource" (the test makes one on purpose): not a page error
  page.on('console', (m) => { if (m.type() === 'error' && !m.text().startsWith('Failed to load resource')) pageErrors.push(m.text()); });
  const slot1 = page.locator('#slots tr[data-slot="SLOT1"]');
  const led = page.locator('#led');
  const logHas = (id) => page.waitForSelector(`#log tr[data-id="${id}"]`, { state: 'attached', timeout: 60_000 });

  await step('the page opens and goes live', async () => {
    await page.goto(url);
    await page.waitForSelector('#conn[data-state="live"]', { timeout: 20_000 });
    await page.waitForSelector('#plan g[data-slot="SLOT1"][data-status="free"]', { timeout: 10_000 });
  });
  await step('speed 20x', async () => {
    await page.click('button[data-speed="20"]');
    await page.waitForSelector('button[data-speed="20"].active', { timeout: 10_000 });
  });
  await step('a bad input is refused with what is wrong and what is allowed', async () => {
    await page.fill('#f-product input[name="weight"]', '0');
    await page.click('#f-product button');
    await page.waitForSelector('#status[data-kind="error"]', { timeout: 10_000 });
    const t = await page.textContent('#status');
    if (!/weight/.test(t) || !/allowed/.test(t)) throw new Error(`status says "${t}"`);
  });
  await step('register product 42 (120 kg)', async () => {
    await page.fill('#f-product input[name="productId"]', '42');
    await page.fill('#f-product input[name="weight"]', '120');
    await page.click('#f-product button');
    await page.waitForSelector('#status[data-kind="ok"]', { timeout: 10_000 });
    await logHas('createdProduct');
  });
  await step('request its load: SLOT1 is reserved', async () => {
    await page.fill('#f-load input[name="pid"]', '42');
    await page.click('#f-load button');
    await logHas('loadedProduct');
    await page.waitForSelector('#slots tr[data-slot="SLOT1"][data-status="reserved"]', { timeout: 30_000 });
  });
  await step('deliver the container: the robot carries it and SLOT1 turns occupied by PID 42', async () => {
    await page.fill('#f-deliver input[name="pid"]', '42');
    await page.click('#f-deliver button');
    await page.waitForSelector('#slots tr[data-slot="SLOT1"][data-status="occupied"]', { timeout: 120_000 });
    const cells = await slot1.locator('td').allTextContents();
    if (cells[2] !== '42' || cells[3] !== '120') throw new Error(`SLOT1 row is ${cells.join(' | ')}`);
    const load = await page.textContent('#load');
    if (Number(load) !== 120) throw new Error(`load shows ${load}`);
    await page.waitForSelector('#plan g[data-slot="SLOT1"][data-status="occupied"]', { timeout: 5_000 });
  });
  await step('the camera shows a rendered frame', async () => {
    await page.waitForFunction(() => { const i = document.getElementById('camera'); return i.complete && i.naturalWidth > 0; }, null, { timeout: 20_000 });
  });
  await step('a page that joins late gets the whole state first', async () => {
    const late = await browser.newPage();
    await late.goto(url);
    await late.waitForSelector('#slots tr[data-slot="SLOT1"][data-status="occupied"]', { timeout: 10_000 });
    await late.waitForSelector('#log tr[data-id="movedProduct"]', { state: 'attached', timeout: 5_000 });
    await late.close();
  });
  await step('the message log filters by id and by actor', async () => {
    await page.fill('#f-id', 'slot_changed');
    const ids = await page.locator('#log tbody tr').evaluateAll((rs) => rs.map((r) => r.dataset.id));
    if (ids.length === 0 || ids.some((i) => i !== 'slot_changed')) throw new Error(`rows: ${ids.join(',')}`);
    await page.fill('#f-id', '');
    await page.selectOption('#f-actor', 'productservice');
    const actors = await page.locator('#log tbody tr').evaluateAll((rs) => rs.map((r) => `${r.dataset.from}>${r.dataset.to}`));
    if (actors.length === 0 || actors.some((a) => !a.includes('productservice'))) throw new Error(`rows: ${actors.join(',')}`);
    await page.selectOption('#f-actor', '');
  });
  await step('the whole log downloads from the page: every message so far, in order', async () => {
    const href = await page.getAttribute('#log-download', 'href');
    const got = await page.evaluate(async (h) => {
      const r = await fetch(h);
      return { status: r.status, disposition: r.headers.get('content-disposition'), text: await r.text() };
    }, href);
    if (got.status !== 200 || !/attachment/.test(got.disposition || '')) throw new Error(`GET ${href}: ${got.status} ${got.disposition}`);
    if (!got.text.endsWith('\n')) throw new Error('the log does not end with a complete line');
    const lines = got.text.trimEnd().split('\n').map((l) => JSON.parse(l));
    lines.forEach((m, i) => { if (m.seq !== i + 1) throw new Error(`line ${i + 1} has seq ${m.seq}`); });
    for (const id of ['sonardata', 'createdProduct', 'movedProduct']) if (!lines.some((m) => m.id === id)) throw new Error(`no ${id} in the log`);
  });
  await step('LED off before the fault', async () => {
    if ((await led.getAttribute('data-state')) !== 'off') throw new Error('LED is on');
  });
  await step('inject a sonar fault (out_of_range, 8 s): the LED turns on', async () => {
    await page.selectOption('#f-sonar select[name="mode"]', 'out_of_range');
    await page.fill('#f-sonar input[name="duration_s"]', '8');
    await page.click('#f-sonar button');
    await page.waitForSelector('#led[data-state="on"]', { timeout: 30_000 });
    await logHas('sonar_error');
  });
  await page.screenshot({ path: path.join(outDir, 'serve-fault.png'), fullPage: true });
  await step('the sonar recovers: problem_solved, the LED turns off', async () => {
    await logHas('problem_solved');
    await page.waitForSelector('#led[data-state="off"]', { timeout: 30_000 });
  });
  await step('the block-cell and wheel-slip forms send actions the twin accepts', async () => {
    for (const form of ['#f-block', '#f-slip']) {
      await page.evaluate(() => { document.getElementById('status').dataset.kind = ''; });
      await page.click(`${form} button`);
      await page.waitForSelector('#status[data-kind="ok"]', { timeout: 10_000 });
    }
    await page.fill('#f-block input[name="x"]', '99');
    await page.click('#f-block button');
    await page.waitForSelector('#status[data-kind="error"]', { timeout: 10_000 });
    const t = await page.textContent('#status');
    if (!/\/cell/.test(t)) throw new Error(`status says "${t}"`);
  });
  await step('fork 3 what-ifs from now (motor fault, delays 0-4 s): their verdicts come while the live run goes on', async () => {
    const t0 = Number(await page.textContent('#simtime'));
    await page.selectOption('#f-whatif select[name="kind"]', 'motor_fault');
    await page.fill('#f-whatif input[name="param"]', '0.2');
    await page.fill('#f-whatif input[name="n"]', '3');
    await page.fill('#f-whatif input[name="from"]', '0');
    await page.fill('#f-whatif input[name="to"]', '4');
    await page.fill('#f-whatif input[name="horizon_s"]', '20');
    await page.click('#f-whatif button');
    await page.waitForSelector('#whatif-status[data-kind="ok"]', { timeout: 10_000 });
    await page.waitForFunction(() => {
      const rows = [...document.querySelectorAll('#whatifs tbody tr')];
      return rows.length === 3 && rows.every((r) => r.dataset.state === 'passed' || r.dataset.state === 'failed');
    }, null, { timeout: 120_000 });
    const rows = await page.locator('#whatifs tbody tr').evaluateAll((rs) => rs.map((r) => [r.dataset.state, ...[...r.cells].map((c) => c.textContent)]));
    const faults = rows.map((r) => Number(r[3]));
    if (new Set(faults).size !== 3) throw new Error(`the three what-ifs' fault times are ${faults.join(', ')}`);
    if (rows.some((r) => r[2] !== 'motor_fault' || !/loaded/.test(r[5]))) throw new Error(`rows: ${JSON.stringify(rows)}`);
    const t1 = Number(await page.textContent('#simtime'));
    if (!(t1 > t0)) throw new Error(`the live run did not go on: t ${t0} -> ${t1}`);
    // each what-if's clip: a link on its row, served as an MP4
    const clips = await page.locator('#whatifs tbody tr a[data-clip]').evaluateAll((as) => as.map((a) => a.getAttribute('href')));
    if (clips.length !== 3) throw new Error(`${clips.length} clip links (3 wanted): ${JSON.stringify(rows)}`);
    const got = await page.evaluate(async (href) => {
      const r = await fetch(href);
      const b = new Uint8Array(await r.arrayBuffer());
      return { status: r.status, type: r.headers.get('content-type'), size: b.length, box: String.fromCharCode(...b.slice(4, 8)) };
    }, clips[0]);
    if (got.status !== 200 || !/^video\/mp4/.test(got.type) || got.size < 1000 || got.box !== 'ftyp') throw new Error(`the clip ${clips[0]}: ${JSON.stringify(got)}`);
    // a bad request is refused with what is allowed
    await page.fill('#f-whatif input[name="n"]', '99');
    await page.click('#f-whatif button');
    await page.waitForSelector('#whatif-status[data-kind="error"]', { timeout: 10_000 });
    if (!/allowed/.test(await page.textContent('#whatif-status'))) throw new Error('no "allowed" in the refusal');
    await page.fill('#f-whatif input[name="n"]', '3');
  });
  await page.screenshot({ path: path.join(outDir, 'serve-whatif.png'), fullPage: true });
  await step('reset: back to the scenario\'s start', async () => {
    await page.click('#reset');
    await page.waitForSelector('#slots tr[data-slot="SLOT1"][data-status="free"]', { timeout: 20_000 });
    const load = await page.textContent('#load');
    if (Number(load) !== 0) throw new Error(`load shows ${load}`);
  });
  check(pageErrors.length === 0, `no errors in the page (${pageErrors.join('; ')})`);
} catch (e) {
  // the failing step is already counted
} finally {
  try {
    const pages = browser ? browser.contexts().flatMap((c) => c.pages()) : [];
    if (pages.length) await pages[0].screenshot({ path: path.join(outDir, 'serve-end.png'), fullPage: true });
  } catch {}
}
console.log(`screenshots in ${outDir}`);
console.log(`${passed} passed, ${failed} failed`);
await cleanup(failed === 0 && passed > 0 ? 0 : 1);
