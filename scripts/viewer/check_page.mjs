// Opens a page msos wrote in headless Chromium (Debian's, through puppeteer-core: nothing is
// downloaded) and prints what a test needs to know, as one JSON line on stdout:
//   viewer     document.body.dataset.viewer ("ready", "error", "loading", or null: no 3D view)
//   meshes, boxes   what the 3D view drew (data-meshes, data-boxes)
//   view_error the 3D view's error text, if any
//   canvas     {width, height, non_background}: the share of the 3D view's pixels that differ
//              from its background colour (a blank view is 0)
//   images     [{src, width, height}] of every <img> (0 x 0: it did not load)
//   console_errors, console_warnings, failed_requests
// and writes a screenshot of the window to SCREENSHOT.
//
//   node scripts/viewer/check_page.mjs PAGE.html SCREENSHOT.png
//
// CHROMIUM names the browser (default /usr/bin/chromium). WebGL runs on SwiftShader (CPU).
import path from 'node:path';
import puppeteer from 'puppeteer-core';

const [page_file, screenshot] = process.argv.slice(2);
if (!page_file || !screenshot) {
  console.error('usage: node check_page.mjs PAGE.html SCREENSHOT.png');
  process.exit(2);
}
const browser = await puppeteer.launch({
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--disable-gpu-sandbox', '--no-first-run'],
});
try {
  const page = await browser.newPage();
  await page.setViewport({ width: 1400, height: 1000 });
  const console_errors = [];
  const console_warnings = [];
  const failed_requests = [];
  page.on('console', (m) => {
    if (m.type() === 'error') console_errors.push(m.text());
    if (m.type() === 'warn' || m.type() === 'warning') console_warnings.push(m.text());
  });
  page.on('pageerror', (e) => console_errors.push(String(e)));
  page.on('requestfailed', (r) => failed_requests.push(r.url()));
  await page.goto('file://' + path.resolve(page_file), { waitUntil: 'load', timeout: 120000 });
  const has_viewer = await page.evaluate(() => document.body.dataset.viewer !== undefined);
  if (has_viewer) {
    await page.waitForFunction(() => document.body.dataset.viewer !== 'loading', { timeout: 120000 });
    // The backdrop texture loads after the meshes; give it a frame or two.
    await new Promise((r) => setTimeout(r, 500));
  }
  const state = await page.evaluate(() => {
    const canvas = document.querySelector('#view3d canvas');
    let pixels = null;
    if (canvas) {
      const off = document.createElement('canvas');
      off.width = canvas.width;
      off.height = canvas.height;
      const ctx = off.getContext('2d');
      ctx.drawImage(canvas, 0, 0);
      const d = ctx.getImageData(0, 0, off.width, off.height).data;
      let differ = 0;
      for (let i = 0; i < d.length; i += 4) {
        if (Math.abs(d[i] - 244) + Math.abs(d[i + 1] - 244) + Math.abs(d[i + 2] - 244) > 24) differ++;
      }
      pixels = { width: off.width, height: off.height, non_background: differ / Math.max(1, off.width * off.height) };
    }
    const b = document.body.dataset;
    return {
      viewer: b.viewer ?? null,
      meshes: b.meshes === undefined ? null : Number(b.meshes),
      boxes: b.boxes === undefined ? null : Number(b.boxes),
      view_error: document.querySelector('#view3d .error')?.textContent ?? null,
      canvas: pixels,
      images: [...document.images].map((img) => ({ src: img.src.startsWith('data:') ? 'data:…' : img.src, width: img.naturalWidth, height: img.naturalHeight })),
    };
  });
  await page.screenshot({ path: screenshot });
  console.log(JSON.stringify({ ...state, console_errors, console_warnings, failed_requests }));
} finally {
  await browser.close();
}
