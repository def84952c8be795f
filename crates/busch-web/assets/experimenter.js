// The experimenter page: participants and their progress, a live plot, the export.
const token = new URLSearchParams(location.search).get('token') || '';
const $ = (s) => document.getElementById(s);
const auth = { authorization: 'Bearer ' + token, 'content-type': 'application/json' };

// Every table and the plot are built as nodes with text content: no server text or stored value
// (participant ids come from recruitment URLs) is ever parsed as HTML.
function el(tag, attrs = {}, ...children) {
  const svg = ['line', 'text', 'polyline', 'title'].includes(tag) && attrs.svg !== false;
  const n = svg ? document.createElementNS('http://www.w3.org/2000/svg', tag) : document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) if (k !== 'svg') n.setAttribute(k, v);
  for (const c of children) n.append(c);
  return n;
}

async function refresh() {
  const r = await fetch('/api/exp/participants', { headers: auth });
  if (r.status !== 200) { $('out').textContent = (await r.json()).error; return; }
  const ps = await r.json();
  $('rows').replaceChildren(...ps.map((p) => el('tr', {},
    el('td', {}, String(p.id)), el('td', {}, String(p.experiment)), el('td', {}, p.consent ? 'yes' : 'no'),
    el('td', {}, `${p.n_done} / ${p.n_trials}`), el('td', {}, p.n_updates.join(' + ')),
    el('td', {}, p.error_percent.length ? p.error_percent[p.error_percent.length - 1].toFixed(0) + ' %' : ''),
    el('td', {}, p.failed_catches === null || p.failed_catches === undefined ? '' : String(p.failed_catches)),
    el('td', {}, p.platform ? String(p.platform) : ''),
    el('td', {}, p.last_press_ms ? new Date(p.last_press_ms).toLocaleTimeString() : ''))));
  plot(ps);
  blocks(ps);
}

// Completion (the study's measure) and error rate per block, live: one row per participant and
// measure, one column per block.
function blocks(ps) {
  const nb = Math.max(0, ...ps.map((p) => Math.max(p.completion_percent.length, p.error_percent.length)));
  const head = el('tr', {}, el('th', {}, 'id'), el('th', {}));
  for (let i = 0; i < nb; i++) head.append(el('th', {}, String(i + 1)));
  $('blocks-head').replaceChildren(head);
  const cells = (v) => Array.from({ length: nb }, (_, i) => el('td', { class: 'v' }, i < v.length ? v[i].toFixed(1) : ''));
  $('blocks-rows').replaceChildren(...ps.flatMap((p) => [
    el('tr', { 'data-id': String(p.id), 'data-measure': 'completion' }, el('td', {}, String(p.id)), el('td', {}, 'completion'), ...cells(p.completion_percent)),
    el('tr', { 'data-id': String(p.id), 'data-measure': 'error' }, el('td', {}), el('td', {}, 'errors'), ...cells(p.error_percent)),
  ]));
}

function plot(ps) {
  const W = 720, H = 260, m = 30, nb = 16, lo = 40, hi = 140;
  const x = (i) => m + (i * (W - 2 * m)) / (nb - 1), y = (v) => H - m - ((v - lo) * (H - 2 * m)) / (hi - lo);
  const nodes = [
    el('line', { x1: m, y1: y(100), x2: W - m, y2: y(100), stroke: '#777', 'stroke-dasharray': '4' }),
    el('text', { x: 4, y: y(100) + 4, fill: '#aaa', 'font-size': '11' }, '100'),
  ];
  const colours = ['#6cf', '#fc6', '#9f9', '#f99', '#c9f', '#fff'];
  ps.forEach((p, k) => {
    const v = p.normalised_t_subject;
    if (v.length < 2) return;
    const pts = v.map((t, i) => `${x(i)},${y(Math.max(lo, Math.min(hi, t)))}`).join(' ');
    nodes.push(el('polyline', { fill: 'none', stroke: colours[k % colours.length], 'stroke-width': '2', points: pts },
      el('title', {}, String(p.id))));
  });
  $('plot').replaceChildren(...nodes);
}

$('create').addEventListener('submit', async (e) => {
  e.preventDefault();
  const body = { id: $('pid').value, experiment: $('exp').value };
  if ($('source').value) body.source = $('source').value;
  const r = await fetch('/api/exp/participants', { method: 'POST', headers: auth, body: JSON.stringify(body) });
  const j = await r.json();
  if (r.status === 200) {
    $('created').replaceChildren('Participant link: ', el('a', { href: j.url }, location.origin + j.url));
  } else {
    $('created').textContent = j.error;
  }
  refresh();
});
$('export').addEventListener('click', async () => {
  const r = await fetch('/api/exp/export', { method: 'POST', headers: auth, body: JSON.stringify({ figures: true }) });
  const j = await r.json();
  $('out').textContent = r.status === 200 ? `written to ${j.out}\n\n${j.tables}` : j.error;
});
$('export-watch').addEventListener('click', async () => {
  const body = { experiment: 'W', figures: true };
  if ($('hash-ids').checked) { body.hash_external_ids = true; body.salt = $('salt').value; }
  const r = await fetch('/api/exp/export', { method: 'POST', headers: auth, body: JSON.stringify(body) });
  const j = await r.json();
  $('out').textContent = r.status === 200 ? `written to ${j.out}\n\n${j.tables}` : j.error;
});
(async () => {
  const r = await fetch('/api/exp/links', { headers: auth });
  if (r.status !== 200) return;
  const j = await r.json();
  $('links').replaceChildren(
    `Generic (${j.experiment} participants): `, el('code', {}, location.origin + j.join), el('br'),
    'Prolific study URL: ', el('code', {}, location.origin + j.prolific));
})();
refresh();
setInterval(refresh, 2000);
