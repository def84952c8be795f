// The watch-and-predict page: consent (the design's text), then per trial a fixation cross, the
// recorded rollout replayed on the requestAnimationFrame clock at the study's control period
// (frame k at k·dt after the first frame of motion), and a press of the cube the participant
// thinks the robot will pick up: F = green (cube 1, left), J = red (cube 0, right). The replay
// stops at the press and the press is sent at once (keepalive: a reload or a closed page after it
// loses nothing); a confidence rating 1–7 follows when the design asks, also sent at once. At the
// end: the completion code and the configured redirect (or the screen-out redirect).
// No server text or stored value is parsed as HTML.
import * as THREE from '/assets/three/three.module.js';
import { $, createView, api, retry, sleep, message, errorText, shapeMesh, pose } from '/assets/common.js';

// State the browser tests read (window.legible).
const legible = {
  state: 'loading', trial: null, onset: null, press: null, lastReply: null, error: null,
  frames: 0, frameTimes: [], frameIndex: null, stoppedFrame: null, onsetWaiters: [], rated: null,
  waitOnset() { return new Promise((r) => legible.onsetWaiters.push(r)); },
};
window.legible = legible;

// ---- the scene ----
const { renderer, scene, camera, resize } = createView(40);
let links = [], cubes = [];


function buildScene(sc) {
  const white = new THREE.MeshStandardMaterial({ color: 0xe6e6e6, roughness: 0.5 });
  links = sc.link_names.map(() => { const g = new THREE.Group(); scene.add(g); return g; });
  for (const s of sc.shapes) links[s.link].add(shapeMesh(s, white));
  const [tx, ty] = sc.table_size;
  const table = new THREE.Mesh(new THREE.BoxGeometry(tx, ty, 0.04), new THREE.MeshStandardMaterial({ color: 0x8a6d4b }));
  table.position.set(0, 0, sc.table_height - 0.02);
  scene.add(table);
  // The robot's pedestal, from the floor to its base.
  const [bx, by, bz] = sc.robot_base;
  const mount = new THREE.Mesh(new THREE.BoxGeometry(0.2, 0.2, bz), new THREE.MeshStandardMaterial({ color: 0x444a55 }));
  mount.position.set(bx, by, bz / 2 - 0.001);
  scene.add(mount);
  const colours = { red: 0xd9443a, green: 0x3fb950 };
  const h = sc.cube_half_size;
  cubes = sc.colours.map((c) => {
    const m = new THREE.Mesh(new THREE.BoxGeometry(2 * h, 2 * h, 2 * h), new THREE.MeshStandardMaterial({ color: colours[c] }));
    const g = new THREE.Group(); g.add(m); scene.add(g); return g;
  });
  // One fixed camera for every trial: across the table from the robot, slightly above.
  camera.position.set(1.05, 0, sc.table_height + 0.55);
  camera.lookAt(-0.2, 0, sc.table_height + 0.12);
  resize();
}

function show(tr, i) {
  pose(links, tr.links[i]);
  pose(cubes, tr.cubes[i]);
  legible.frameIndex = i;
}

// ---- input ----
const keyCube = { j: 0, f: 1 };
let onPress = null, onRating = null;
addEventListener('keydown', (e) => {
  const k = e.key.toLowerCase();
  if (k in keyCube) {
    if (legible.state === 'fixation') $('feedback').textContent = 'Wait for the robot to move';
    if (onPress) onPress(keyCube[k], 'key', e.timeStamp);
  } else if (/^[1-7]$/.test(k) && onRating) onRating(Number(k));
});
for (const c of [0, 1]) $('key' + c).addEventListener('mousedown', (e) => { if (onPress) onPress(c, 'click', e.timeStamp); });
const ratingButtons = [];
for (let r = 1; r <= 7; r++) {
  const b = document.createElement('button');
  b.textContent = String(r);
  b.addEventListener('click', () => { if (onRating) onRating(r); });
  ratingButtons.push(b);
}
$('rating-buttons').replaceChildren(...ratingButtons);

// ---- a trial ----
// Plays `tr` until the press; resolves with the press. `at` is the input event's timeStamp
// (performance.now()'s clock when the event was created), so a slow frame does not delay it.
function play(tr) {
  return new Promise((done) => {
    legible.state = 'motion';
    legible.onset = null; legible.press = null; legible.pressSent = null;
    legible.frameTimes = []; legible.stoppedFrame = null;
    const last = tr.links.length - 1;
    let stopped = false;
    onPress = (cube, source, at) => {
      if (legible.state !== 'motion' || legible.press || legible.onset === null) return;
      const t = (at - legible.onset) / 1000;
      legible.press = { cube, t, source, handlingMs: performance.now() - at };
      stopped = true;
      legible.stoppedFrame = legible.frameIndex;
      $('key' + cube).classList.add('chosen');
      // Sent now: the answer is stored even if the page goes away.
      const body = { trial: tr.trial, pressed: cube, t_subject: t, onset_epoch_ms: legible.onsetEpoch, source };
      legible.pressSent = retry(() => api('POST', 'press', body, true));
      onPress = null;
      done(legible.press);
    };
    const step = (ts) => {
      if (stopped) return;  // the replay stops at the press
      if (legible.onset === null) {
        legible.onset = ts;
        legible.onsetEpoch = performance.timeOrigin + ts;
        const w = legible.onsetWaiters; legible.onsetWaiters = [];
        w.forEach((r) => r({ trial: tr.trial }));
      }
      const el = (ts - legible.onset) / 1000;
      show(tr, Math.min(last, Math.max(0, Math.floor(el / tr.dt + 1e-9))));
      renderer.render(scene, camera);
      legible.frames++;
      legible.frameTimes.push(ts);
      requestAnimationFrame(step);  // after the last frame the robot holds still until the press
    };
    requestAnimationFrame(step);
  });
}

function askRating(trial) {
  return new Promise((done) => {
    legible.state = 'rating';
    $('rating').classList.add('on');
    onRating = (r) => {
      onRating = null;
      $('rating').classList.remove('on');
      legible.rated = { trial, rating: r };
      legible.ratingSent = retry(() => api('POST', 'rating', { trial, rating: r }, true));
      done(r);
    };
  });
}

function safeRedirect(url) {
  return typeof url === 'string' && /^https?:\/\//.test(url) ? url : null;
}

async function finish() {
  const st = await retry(() => api('GET', 'status'));
  const s = st.json || {};
  legible.state = 'done';
  legible.final = s;
  const url = safeRedirect(s.redirect);
  legible.redirect = url;
  if (s.screened_out) message('Thank you', 'The study has ended.', url ? 'You are being redirected…' : '');
  else if (s.completion_code) message('Thank you!', 'The session is complete.', `Your completion code: ${s.completion_code}`, url ? 'You are being redirected…' : '');
  else message('Thank you!', 'The session is complete.');
  if (url) { await sleep(1500); location.assign(url); }
}

async function runTrials(st) {
  for (;;) {
    legible.state = 'loading';
    const r = await retry(() => api('GET', 'trial'));
    if (r.status === 410) { await finish(); return; }
    if (r.status !== 200) { legible.state = 'error'; legible.error = r.json; message(null, `Error: ${errorText(r)}`); return; }
    const tr = r.json;
    legible.trial = tr.trial;
    legible.nTrials = tr.n_trials;
    legible.nFrames = tr.links.length;
    legible.dt = tr.dt;
    $('hud').textContent = `Trial ${tr.trial + 1} of ${tr.n_trials}`;
    $('key0').classList.remove('chosen'); $('key1').classList.remove('chosen');
    show(tr, 0); renderer.render(scene, camera);
    legible.state = 'fixation';
    $('feedback').textContent = '+';
    await sleep(tr.fixation_ms);
    $('feedback').textContent = '';
    await play(tr);
    legible.state = 'sending';
    const reply = await legible.pressSent;
    legible.lastReply = reply;
    if (reply.status !== 200) { legible.state = 'error'; legible.error = reply.json; message(null, `Error: ${errorText(reply)}`, 'Reload the page to continue.'); return; }
    if (tr.confidence) {
      await askRating(tr.trial);
      const rr = await legible.ratingSent;
      legible.lastRating = { trial: tr.trial, status: rr.status, json: rr.json };
      if (rr.status !== 200) { legible.state = 'error'; legible.error = rr.json; message(null, `Error: ${errorText(rr)}`); return; }
    }
    if (reply.json.finished) { await finish(); return; }
  }
}

async function main() {
  const st = await retry(() => api('GET', 'status'));
  if (st.status !== 200) { legible.state = 'error'; legible.error = st.json; message(null, errorText(st)); return; }
  if (st.json.kind !== 'watch') { location.replace(`/p/${location.pathname.split('/').pop()}${location.search}`); return; }
  const sc = await retry(() => fetch('/api/scene/watch').then((r) => r.json()));
  buildScene(sc);
  renderer.render(scene, camera);
  // A rating asked for but not given (a reload or a closed page while asking): asked first.
  const pending = st.json.pending_rating;
  if (pending !== null && pending !== undefined) {
    await askRating(pending);
    const rr = await legible.ratingSent;
    legible.lastRating = { trial: pending, status: rr.status, json: rr.json };
  }
  if (st.json.done) { await finish(); return; }
  if (!st.json.consent) {
    const paragraphs = String(st.json.consent_text).split(/\n\s*\n/).map((t) => { const p = document.createElement('p'); p.textContent = t; return p; });
    $('consent-text').replaceChildren(...paragraphs);
    $('n-trials').textContent = String(st.json.n_trials - st.json.n_done);
    $('minutes').textContent = `${st.json.minutes} minute${st.json.minutes === 1 ? '' : 's'}`;
    legible.state = 'consent';
    $('consent').classList.add('on');
    $('agree').addEventListener('change', (e) => { $('start').disabled = !e.target.checked; });
    await new Promise((r) => $('start').addEventListener('click', r));
    const c = await retry(() => api('POST', 'consent'));
    if (c.status !== 200) { legible.state = 'error'; message(null, errorText(c)); return; }
    $('consent').classList.remove('on');
  }
  await runTrials(st.json);
}
main();
