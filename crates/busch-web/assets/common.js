// What both participant pages share: the participant's id and key from the URL, the API client,
// retries, messages as text nodes (no server text or stored value is ever parsed as HTML), and
// the arm's primitive shapes as three.js meshes.
import * as THREE from '/assets/three/three.module.js';

export const id = decodeURIComponent(location.pathname.split('/').pop());
export const key = new URLSearchParams(location.search).get('key') || '';
export const $ = (s) => document.getElementById(s);
export const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// `keepalive`: the request outlives the page (an answer given just before a reload or a close).
export async function api(method, path, body, keepalive = false) {
  const r = await fetch(`/api/p/${encodeURIComponent(id)}/${path}`, {
    method, keepalive, headers: { 'x-participant-key': key, 'content-type': 'application/json' },
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  const text = await r.text();
  let json = null;
  try { json = JSON.parse(text); } catch (_) { /* not JSON */ }
  return { status: r.status, json };
}

// Network failures (a closed lid, a restarting server) are retried; 4xx answers are not.
export async function retry(fn) {
  for (let i = 0; ; i++) {
    try { return await fn(); } catch (_) { await sleep(Math.min(5000, 250 * (i + 1))); }
  }
}

// A heading (or null) and paragraphs, as text: the server's error messages are shown verbatim.
export function message(title, ...paragraphs) {
  const nodes = [];
  if (title !== null) { const h = document.createElement('h2'); h.textContent = title; nodes.push(h); }
  for (const t of paragraphs) { const p = document.createElement('p'); p.textContent = String(t); nodes.push(p); }
  $('message-text').replaceChildren(...nodes);
  $('message').classList.add('on');
}
export const errorText = (r) => String((r && r.json && r.json.error) || `the server answered ${r && r.status}`);
export function clearMessage() { $('message').classList.remove('on'); }

// One primitive shape of a link (URDF conventions: cylinders and capsules along z).
export function shapeMesh(s, material) {
  let g;
  if (s.kind === 'box') g = new THREE.BoxGeometry(s.size[0], s.size[1], s.size[2]);
  else if (s.kind === 'sphere') g = new THREE.SphereGeometry(s.size[0], 24, 16);
  else if (s.kind === 'cylinder') g = new THREE.CylinderGeometry(s.size[0], s.size[0], s.size[1], 32).rotateX(Math.PI / 2);
  else g = new THREE.CapsuleGeometry(s.size[0], s.size[1], 8, 24).rotateX(Math.PI / 2);
  const m = new THREE.Mesh(g, material);
  m.position.set(s.origin[0], s.origin[1], s.origin[2]);
  m.quaternion.set(s.origin[3], s.origin[4], s.origin[5], s.origin[6]);
  return m;
}

// The page's 3-D view on the #view canvas: renderer, scene (lights, z up), camera of `fov`
// degrees, kept at the window's size.
export function createView(fov) {
  const renderer = new THREE.WebGLRenderer({ canvas: $('view'), antialias: true, preserveDrawingBuffer: true });
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0x20242b);
  const camera = new THREE.PerspectiveCamera(fov, 1, 0.05, 20);
  camera.up.set(0, 0, 1);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 2.0));
  const sun = new THREE.DirectionalLight(0xffffff, 1.5);
  sun.position.set(2, 1, 3);
  scene.add(sun);
  const resize = () => {
    renderer.setSize(innerWidth, innerHeight, false);
    camera.aspect = innerWidth / innerHeight;
    camera.updateProjectionMatrix();
  };
  addEventListener('resize', () => { resize(); renderer.render(scene, camera); });
  return { renderer, scene, camera, resize };
}

// Poses `groups[i]` at `frame[i]` = [x, y, z, qx, qy, qz, qw].
export function pose(groups, frame) {
  for (let i = 0; i < groups.length; i++) {
    const p = frame[i];
    groups[i].position.set(p[0], p[1], p[2]);
    groups[i].quaternion.set(p[3], p[4], p[5], p[6]);
  }
}
