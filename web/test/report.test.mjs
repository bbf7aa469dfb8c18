// Browser test of `posegen report`: headless Debian Chromium driven by playwright-core.
// Run through CTest (tests/CMakeLists.txt) or: POSEGEN_BINARY=build/posegen node --test web/test/
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { mkdtempSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { chromium } from 'playwright-core';

const binary = process.env.POSEGEN_BINARY || new URL('../../build/posegen', import.meta.url).pathname;
const work = mkdtempSync(join(tmpdir(), 'posegen-report-'));

// Writes a float32 or int64 .npy (format 1.0).
function writeNpy(path, shape, values, dtype) {
  let header = `{'descr': '${dtype}', 'fortran_order': False, 'shape': (${shape.join(', ')}${shape.length === 1 ? ',' : ''}), }`;
  header += ' '.repeat((64 - ((10 + header.length + 1) % 64)) % 64) + '\n';
  const prefix = Buffer.alloc(10);
  Buffer.from([0x93, 0x4e, 0x55, 0x4d, 0x50, 0x59, 1, 0]).copy(prefix);
  prefix.writeUInt16LE(header.length, 8);
  const body = dtype === '<f4' ? Buffer.from(new Float32Array(values).buffer) : Buffer.from(new BigInt64Array(values.map(BigInt)).buffer);
  writeFileSync(path, Buffer.concat([prefix, Buffer.from(header, 'latin1'), body]));
}

// Stick figures (SMPL-24 order, y down) that wave an arm and walk along x.
function motions(count, frames) {
  const rest = [[0, 0, 0], [0.1, 0.1, 0], [-0.1, 0.1, 0], [0, -0.1, 0], [0.1, 0.5, 0], [-0.1, 0.5, 0], [0, -0.25, 0],
    [0.1, 0.9, 0], [-0.1, 0.9, 0], [0, -0.3, 0], [0.1, 0.95, 0.1], [-0.1, 0.95, 0.1], [0, -0.5, 0], [0.1, -0.45, 0],
    [-0.1, -0.45, 0], [0, -0.62, 0], [0.2, -0.45, 0], [-0.2, -0.45, 0], [0.45, -0.45, 0], [-0.45, -0.45, 0],
    [0.7, -0.45, 0], [-0.7, -0.45, 0], [0.78, -0.45, 0], [-0.78, -0.45, 0]];
  const values = [];
  for (let n = 0; n < count; ++n)
    for (let t = 0; t < frames; ++t)
      for (let j = 0; j < 24; ++j) {
        const wave = (j === 18 || j === 20 || j === 22) ? Math.sin(t * 0.3 + n) * 0.3 : 0;
        values.push(rest[j][0] + t * 0.01, rest[j][1] + wave, rest[j][2]);
      }
  return values;
}

const COUNT = 5, FRAMES = 40;
const motionsPath = join(work, 'motions.npy'), labelsPath = join(work, 'labels.npy');
writeNpy(motionsPath, [COUNT, FRAMES, 72], motions(COUNT, FRAMES), '<f4');
writeNpy(labelsPath, [COUNT], [0, 1, 4, 10, 11], '<i8');
const metricsPath = join(work, 'metrics.json');
writeFileSync(metricsPath, JSON.stringify({ source: 'test', metrics: { fid: { mean: 0.5, ci95: 0.01 }, accuracy: { mean: 0.9, ci95: 0.02 } } }));
const runDir = mkdtempSync(join(work, 'run-'));
writeFileSync(join(runDir, 'log.csv'), 'iteration,total,recon,kld,kld_f,iterations_per_second\n10,3,2.9,50,0,2\n20,2,1.9,40,0,2\n30,1.5,1.4,35,0,2\n');

function posegen(args) {
  try {
    return { code: 0, output: execFileSync(binary, args, { encoding: 'utf8', stdio: ['ignore', 'pipe', 'pipe'] }) };
  } catch (error) {
    return { code: error.status, output: String(error.stdout) + String(error.stderr) };
  }
}

test('the report opens from disk, draws, plays and lists every sequence', async () => {
  const report = join(work, 'report.html');
  const made = posegen(['report', '--motions', motionsPath, '--labels', labelsPath, '--metrics', metricsPath, '--run', runDir, '--out', report]);
  assert.equal(made.code, 0, made.output);
  // A fresh profile directory for every run.
  const browser = await chromium.launchPersistentContext(mkdtempSync(join(work, 'profile-')), {
    executablePath: '/usr/bin/chromium',
    headless: true,
    viewport: { width: 1000, height: 700 },
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--enable-unsafe-swiftshader', '--disable-background-networking',
      '--disable-component-update', '--disable-sync', '--no-first-run'],
  });
  try {
    const page = await browser.newPage();
    const errors = [];
    page.on('console', (message) => { if (message.type() === 'error') errors.push(message.text()); });
    page.on('pageerror', (error) => errors.push(String(error)));
    await page.goto('file://' + report);
    await page.waitForFunction(() => window.posegenState !== undefined);
    await page.waitForTimeout(300);

    assert.equal(await page.locator('.card').count(), COUNT);
    const cards = await page.locator('.card').allTextContents();
    assert.ok(cards[3].includes('boxing'), cards[3]);
    assert.ok((await page.locator('#metrics').textContent()).includes('fid'));
    assert.equal(await page.locator('svg.loss-curve').count(), 4);

    // The canvas shows more than its white background.
    const drawn = await page.evaluate(() => {
      const canvas = document.querySelector('#view canvas');
      const copy = document.createElement('canvas');
      copy.width = canvas.width; copy.height = canvas.height;
      const context = copy.getContext('2d');
      context.drawImage(canvas, 0, 0);
      const pixels = context.getImageData(0, 0, copy.width, copy.height).data;
      let coloured = 0;
      for (let i = 0; i < pixels.length; i += 4) if (pixels[i] < 200 || pixels[i + 1] < 200 || pixels[i + 2] < 200) ++coloured;
      return coloured;
    });
    assert.ok(drawn > 200, `only ${drawn} non-background pixels`);

    const before = await page.locator('#frame-counter').textContent();
    const shotBefore = await page.locator('#view canvas').screenshot();
    await page.click('#play');
    await page.waitForTimeout(700);
    const after = await page.locator('#frame-counter').textContent();
    const shotAfter = await page.locator('#view canvas').screenshot();
    assert.notEqual(after, before);
    assert.ok(!shotBefore.equals(shotAfter), 'the view did not change while playing');

    // Selecting another card switches the sequence.
    await page.locator('.card').nth(2).click();
    assert.equal(await page.evaluate(() => window.posegenState.sequence), 2);
    assert.deepEqual(errors, []);
  } finally {
    await browser.close();
  }
});

test('the first view frames the whole body and its path, and names each segment of a sequence of actions', async () => {
  const sampled = join(work, 'sequence.npy'), labels = join(work, 'sequence_labels.npy'), report = join(work, 'sequence.html');
  const made = posegen(['generate', '--actions', 'boxing:40,walk:40', '--count', '2', '--seed', '3', '--out', sampled]);
  assert.equal(made.code, 0, made.output);
  const reported = posegen(['report', '--motions', sampled, '--labels', labels, '--out', report]);
  assert.equal(reported.code, 0, reported.output);
  for (const viewport of [{ width: 1400, height: 900 }, { width: 700, height: 1000 }]) {
    const browser = await chromium.launchPersistentContext(mkdtempSync(join(work, 'profile-')), {
      executablePath: '/usr/bin/chromium', headless: true, viewport,
      args: ['--headless', '--no-sandbox', '--disable-gpu', '--enable-unsafe-swiftshader', '--no-first-run'],
    });
    try {
      const page = await browser.newPage();
      await page.goto('file://' + report);
      await page.waitForFunction(() => window.posegenState !== undefined);
      for (const sequence of [0, 1]) {
        await page.locator('.card').nth(sequence).click();
        const framing = await page.evaluate(() => window.posegenFraming());
        assert.ok(framing <= 1 && framing > 0.6, `sequence ${sequence} at ${viewport.width}x${viewport.height}: extent ${framing}`);
      }
      assert.ok((await page.locator('.card').first().textContent()).includes('boxing > walk'));
      assert.ok((await page.locator('#frame-counter').textContent()).includes('boxing'));
      // 40 boxing frames, a 15-frame transition, 40 walk frames.
      await page.locator('#scrub').fill('45');
      assert.ok((await page.locator('#frame-counter').textContent()).includes('frame 46 / 95 \u00b7 boxing to walk'));
      await page.locator('#scrub').fill('60');
      assert.ok((await page.locator('#frame-counter').textContent()).includes('frame 61 / 95 \u00b7 walk'));
    } finally {
      await browser.close();
    }
  }
});

test('bad inputs give one clear line and a non-zero exit', () => {
  const wrongLabels = join(work, 'wrong_labels.npy');
  writeNpy(wrongLabels, [3], [0, 1, 2], '<i8');
  const cases = [
    [['report', '--motions', motionsPath, '--labels', wrongLabels, '--out', join(work, 'x.html')], '3 labels for 5 motions'],
    [['report', '--motions', motionsPath, '--skeleton', 'nosuchskeleton', '--out', join(work, 'x.html')], 'unknown skeleton'],
    [['report', '--motions', motionsPath, '--metrics', join(work, 'missing.json'), '--out', join(work, 'x.html')], 'metrics file not found'],
  ];
  for (const [args, expected] of cases) {
    const result = posegen(args);
    assert.notEqual(result.code, 0, args.join(' '));
    assert.ok(result.output.includes(expected), result.output);
    assert.equal(result.output.trim().split('\n').length, 1, result.output);
  }
});
