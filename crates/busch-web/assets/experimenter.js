// The experimenter page: participants and their progress, a live plot, the export.
const token = new URLSearchParams(location.search).get('token') || '';
const $ = (s) => document.getElementById(s);
const auth = { authorization: 'Bearer ' + token, 'content-type': 'application/json' };

async function refresh() {
  const r = await fetch('/api/exp/participants', { headers: auth });
  if (r.status !== 200) { $('out').textContent = (await r.json()).error; return; }
  const ps = await r.json();
  $('rows').innerHTML = ps.map((p) => `<tr><td>${p.id}</td><td>${p.experiment}</td><td>${p.consent ? 'yes' : 'no'}</td>
    <td>${p.n_done} / ${p.n_trials}</td><td>${p.n_updates.join(' + ')}</td>
    <td>${p.error_percent.length ? p.error_percent[p.error_percent.length - 1].toFixed(0) + ' %' : ''}</td>
    <td>${p.last_press_ms ? new Date(p.last_press_ms).toLocaleTimeString() : ''}</td></tr>`).join('');
  plot(ps);
  blocks(ps);
}

// Completion (the study's measure) and error rate per block, live: one row per participant and
// measure, one column per block.
function blocks(ps) {
  const nb = Math.max(0, ...ps.map((p) => Math.max(p.completion_percent.length, p.error_percent.length)));
  let head = '<tr><th>id</th><th></th>';
  for (let i = 0; i < nb; i++) head += `<th>${i + 1}</th>`;
  $('blocks-head').innerHTML = head + '</tr>';
  const cells = (v) => {
    let s = '';
    for (let i = 0; i < nb; i++) s += `<td class="v">${i < v.length ? v[i].toFixed(1) : ''}</td>`;
    return s;
  };
  $('blocks-rows').innerHTML = ps.map((p) =>
    `<tr data-id="${p.id}" data-measure="completion"><td>${p.id}</td><td>completion</td>${cells(p.completion_percent)}</tr>` +
    `<tr data-id="${p.id}" data-measure="error"><td></td><td>errors</td>${cells(p.error_percent)}</tr>`).join('');
}

function plot(ps) {
  const W = 720, H = 260, m = 30, nb = 16, lo = 40, hi = 140;
  const x = (i) => m + (i * (W - 2 * m)) / (nb - 1), y = (v) => H - m - ((v - lo) * (H - 2 * m)) / (hi - lo);
  let s = `<line x1="${m}" y1="${y(100)}" x2="${W - m}" y2="${y(100)}" stroke="#777" stroke-dasharray="4"/>`;
  s += `<text x="4" y="${y(100) + 4}" fill="#aaa" font-size="11">100</text>`;
  const colours = ['#6cf', '#fc6', '#9f9', '#f99', '#c9f', '#fff'];
  ps.forEach((p, k) => {
    const v = p.normalised_t_subject;
    if (v.length < 2) return;
    const pts = v.map((t, i) => `${x(i)},${y(Math.max(lo, Math.min(hi, t)))}`).join(' ');
    s += `<polyline fill="none" stroke="${colours[k % colours.length]}" stroke-width="2" points="${pts}"><title>${p.id}</title></polyline>`;
  });
  $('plot').innerHTML = s;
}

$('create').addEventListener('submit', async (e) => {
  e.preventDefault();
  const body = { id: $('pid').value, experiment: $('exp').value };
  if ($('source').value) body.source = $('source').value;
  const r = await fetch('/api/exp/participants', { method: 'POST', headers: auth, body: JSON.stringify(body) });
  const j = await r.json();
  $('created').innerHTML = r.status === 200 ? `Participant link: <a href="${j.url}">${location.origin}${j.url}</a>` : j.error;
  refresh();
});
$('export').addEventListener('click', async () => {
  const r = await fetch('/api/exp/export', { method: 'POST', headers: auth, body: JSON.stringify({ figures: true }) });
  const j = await r.json();
  $('out').textContent = r.status === 200 ? `written to ${j.out}\n\n${j.tables}` : j.error;
});
refresh();
setInterval(refresh, 2000);
