// The participant page: consent, then trials until the session is complete.
// Each trial: fetch the motion (per-frame link poses computed on the server from the URDF's FK),
// a short fixation, then playback on the requestAnimationFrame clock. T_subject is
// performance.now() at the press minus the rAF timestamp of the first frame of motion.
// The press is sent the moment it is made (the motion plays on): a reload or a closed page after
// it loses nothing. No server text or stored value is parsed as HTML: messages are text nodes.
import * as THREE from '/assets/three/three.module.js';
import { $, createView, api, retry, sleep, message, errorText, clearMessage, shapeMesh, pose as poseGroups, id } from '/assets/common.js';

const FIXATION_MS = 800, FEEDBACK_MS = 700;

// State the browser tests read (window.legible).
const legible = {
  state: 'loading', trial: null, onset: null, press: null, lastReply: null, error: null,
  paused: false, pauseRequested: false, frames: 0, frameTimes: [], onsetWaiters: [],
  waitOnset() { return new Promise((r) => legible.onsetWaiters.push(r)); },
  hideArm(h) { arm.visible = !h; renderer.render(scene, camera); return true; },
};
window.legible = legible;

// ---- the scene ----
const { renderer, scene, camera, resize } = createView(45);
const arm = new THREE.Group();
scene.add(arm);
let links = [], buttons = [];


function buildScene(sc) {
  const white = new THREE.MeshStandardMaterial({ color: 0xe6e6e6, roughness: 0.5 });
  links = sc.link_names.map(() => { const g = new THREE.Group(); arm.add(g); return g; });
  for (const s of sc.shapes) links[s.link].add(shapeMesh(s, white));
  const [b0, b1] = sc.buttons;
  const cx = (b0[0] + b1[0]) / 2, cy = (b0[1] + b1[1]) / 2;
  // The table reaches from behind the robot's base to the subject's side.
  const x0 = -0.35, x1 = cx + 0.45;
  const table = new THREE.Mesh(new THREE.BoxGeometry(x1 - x0, 1.2, 0.04),
    new THREE.MeshStandardMaterial({ color: 0x8a6d4b }));
  table.position.set((x0 + x1) / 2, cy, sc.table_height - 0.02);
  scene.add(table);
  const colours = [0xd9443a, 0xe8c930];
  buttons = sc.buttons.map((b, i) => {
    const mat = new THREE.MeshStandardMaterial({ color: colours[i], emissive: 0x000000 });
    const m = new THREE.Mesh(new THREE.CylinderGeometry(sc.button_radius, sc.button_radius, sc.button_height, 32).rotateX(Math.PI / 2), mat);
    m.position.set(b[0], b[1], b[2] - sc.button_height / 2);
    scene.add(m);
    return mat;
  });
  // Roughly where the paper's subject stands: across the table, facing the robot.
  camera.position.set(cx + 1.05, cy + 0.25, sc.table_height + 0.7);
  camera.lookAt(cx - 0.25, cy, sc.table_height + 0.25);
  resize();
}

function pose(frame) { poseGroups(links, frame); }
function light(which) { legible.lit = which; buttons.forEach((m, i) => m.emissive.setHex(i === which ? 0x777777 : 0x000000)); }

// ---- input ----
const keyButton = { j: 0, f: 1 };
// `at` is the input event's timeStamp: performance.now()'s clock at the moment the event was
// created, so a busy main thread (a slow frame) does not delay the press time.
function pressed(button, source, at) {
  if (legible.state !== 'motion' || legible.press) return;
  const t = (at - legible.onset) / 1000;
  legible.press = { button, t, source, handlingMs: performance.now() - at };
  $('key' + button).classList.add('chosen');
  // Sent now, not when the motion ends: the answer is stored even if the page goes away.
  const body = { trial: legible.trial, pressed: button, t_subject: t, onset_epoch_ms: legible.onsetEpoch, source };
  legible.pressSent = retry(() => api('POST', 'press', body, true));
}
addEventListener('keydown', (e) => {
  const k = e.key.toLowerCase();
  if (k === 'p') { togglePause(); return; }
  if (k in keyButton) {
    if (legible.state === 'fixation') $('feedback').textContent = 'Wait for the robot to move';
    pressed(keyButton[k], 'key', e.timeStamp);
  }
});
for (const b of [0, 1]) $('key' + b).addEventListener('mousedown', (e) => pressed(b, 'click', e.timeStamp));

function togglePause() {
  if (legible.paused) { legible.paused = false; legible.pauseRequested = false; clearMessage(); resumePause(); }
  else { legible.pauseRequested = true; $('hud').textContent += ' — pausing after this trial'; }
}
let resumePause = () => {};

// ---- a trial ----
function play(tr) {
  return new Promise((done) => {
    legible.state = 'motion';
    legible.onset = null;
    legible.press = null;
    legible.pressSent = null;
    legible.frameTimes = [];
    light(null);
    const end = tr.times[tr.times.length - 1];
    const step = (ts) => {
      if (legible.onset === null) {
        legible.onset = ts;
        legible.onsetEpoch = performance.timeOrigin + ts;
        const w = legible.onsetWaiters; legible.onsetWaiters = [];
        w.forEach((r) => r({ trial: tr.trial }));
      }
      const el = (ts - legible.onset) / 1000;
      const i = Math.min(tr.links.length - 1, Math.max(0, Math.floor(el / tr.dt + 1e-9)));
      pose(tr.links[i]);
      if (tr.robot_pressed !== null && el >= tr.t_robot) light(tr.robot_pressed);
      renderer.render(scene, camera);
      legible.frames++;
      legible.frameTimes.push(ts);
      if (el >= end && legible.press) done(); else requestAnimationFrame(step);
    };
    requestAnimationFrame(step);
  });
}

async function runTrials() {
  for (;;) {
    if (legible.pauseRequested) {
      legible.paused = true; legible.state = 'paused';
      message('Paused', 'Press P to continue.');
      await new Promise((r) => { resumePause = r; });
    }
    legible.state = 'loading';
    const r = await retry(() => api('GET', 'trial'));
    if (r.status === 410) { legible.state = 'done'; message('Thank you!', 'The session is complete.'); return; }
    if (r.status !== 200) { legible.state = 'error'; legible.error = r.json; message(null, `Error: ${errorText(r)}`); return; }
    const tr = r.json;
    legible.trial = tr.trial;
    legible.robotButton = tr.robot_pressed;
    legible.tRobot = tr.t_robot;
    legible.nTrials = tr.n_trials;
    $('hud').textContent = `Trial ${tr.trial + 1} of ${tr.n_trials}`;
    $('key0').classList.remove('chosen'); $('key1').classList.remove('chosen');
    pose(tr.links[0]); light(null); renderer.render(scene, camera);
    legible.state = 'fixation';
    $('feedback').textContent = '+';
    await sleep(FIXATION_MS);
    $('feedback').textContent = '';
    await play(tr);
    legible.state = 'sending';
    const reply = await legible.pressSent;  // sent at the press; usually answered by now
    legible.lastReply = reply;
    if (reply.status !== 200) { legible.state = 'error'; legible.error = reply.json; message(null, `Error: ${errorText(reply)}`, 'Reload the page to continue.'); return; }
    legible.state = 'feedback';
    // The robot may press no button (its exploration can miss both): a neutral message, not ✓/✗.
    legible.feedback = tr.robot_pressed === null ? 'The robot did not press a button'
      : reply.json.record.error ? '✗' : '✓';
    $('feedback').textContent = legible.feedback;
    await sleep(FEEDBACK_MS);
    $('feedback').textContent = '';
  }
}

// About how long `n` trials take: fixation, the motion (with the final hold), feedback, and a
// second for loading and a press after the motion ends; whole minutes, at least 1.
function estimatedMinutes(n, motionS) {
  const perTrialS = (FIXATION_MS + FEEDBACK_MS) / 1000 + motionS + 1.0;
  return Math.max(1, Math.round((n * perTrialS) / 60));
}
legible.estimatedMinutes = estimatedMinutes;

async function main() {
  const st = await retry(() => api('GET', 'status'));
  if (st.status !== 200) { legible.state = 'error'; legible.error = st.json; message(null, errorText(st)); return; }
  // A watch-and-predict participant has its own page.
  if (st.json.kind === 'watch') { location.replace(`/w/${encodeURIComponent(id)}${location.search}`); return; }
  const sc = await retry(() => fetch('/api/scene').then((r) => r.json()));
  buildScene(sc);
  renderer.render(scene, camera);
  if (!st.json.consent) {
    // The session's own length: its trials, and an estimate of the time they take.
    const left = st.json.n_trials - st.json.n_done;
    const min = estimatedMinutes(left, st.json.motion_s);
    $('n-trials').textContent = String(left);
    $('minutes').textContent = `${min} minute${min === 1 ? '' : 's'}`;
    legible.state = 'consent';
    $('consent').classList.add('on');
    $('agree').addEventListener('change', (e) => { $('start').disabled = !e.target.checked; });
    await new Promise((r) => $('start').addEventListener('click', r));
    const c = await retry(() => api('POST', 'consent'));
    if (c.status !== 200) { legible.state = 'error'; message(null, errorText(c)); return; }
    $('consent').classList.remove('on');
  }
  await runTrials();
}
main();
