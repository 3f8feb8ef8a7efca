// tensorcal console: draws the snapshot the console serves (inlined in the page
// at load, then each Server-Sent Event), with hand-written SVG. Read-only but
// for two buttons: acknowledge the alarms, and start the configured session.
'use strict';
(function () {
  const SVG = 'http://www.w3.org/2000/svg';
  let state = window.TENSORCAL_STATE;
  let selected = null;

  function $(id) { return document.getElementById(id); }
  function el(tag, attrs, text) {
    const e = document.createElement(tag);
    for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    return e;
  }
  function sv(tag, attrs, text) {
    const e = document.createElementNS(SVG, tag);
    for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    return e;
  }
  function clear(e) { while (e.firstChild) e.removeChild(e.firstChild); }
  function fix(v, d) { return (typeof v === 'number' && isFinite(v)) ? v.toFixed(d) : '–'; }

  function pickRig() {
    const rigs = (state && state.rigs) || [];
    const m = /rig=([^&]+)/.exec(location.hash);
    const want = m ? decodeURIComponent(m[1]) : selected;
    return rigs.find(r => r.rig === want) || rigs[0] || null;
  }

  function renderRigs() {
    const rigs = state.rigs || [];
    $('rigs-section').hidden = !(state.mode === 'mqtt' || rigs.length > 1);
    const body = $('rigs').tBodies[0];
    clear(body);
    for (const r of rigs) {
      const worst = (r.board || []).find(b => b.state === r.state && b.state !== 'ok');
      const s = r.session || {};
      const tr = el('tr', {'data-rig': r.rig, 'data-state': r.state,
                           'data-selected': String(r.rig === selected)});
      tr.appendChild(el('td', {}, r.rig));
      tr.appendChild(el('td', {'data-state': r.state}, r.state));
      tr.appendChild(el('td', {}, s.status || s.state || ''));
      tr.appendChild(el('td', {}, String((r.targets || []).length)));
      tr.appendChild(el('td', {}, String(r.unacked || 0)));
      tr.appendChild(el('td', {}, worst ? worst.device + ': ' + worst.reason : 'all ok'));
      tr.addEventListener('click', () => { location.hash = 'rig=' + encodeURIComponent(r.rig); });
      body.appendChild(tr);
    }
  }

  function renderBoard(r) {
    $('rig-name').textContent = state.rigs.length > 1 ? '(' + r.rig + ')' : '';
    const ul = $('board');
    clear(ul);
    for (const b of r.board || []) {
      const li = el('li', {'data-device': b.device, 'data-state': b.state, 'data-group': b.group});
      li.appendChild(el('span', {'class': 'name'}, b.device));
      li.appendChild(el('span', {'class': 'reason'}, b.state + ': ' + b.reason));
      ul.appendChild(li);
    }
  }

  function renderAlarms(r) {
    const sec = $('alarms');
    sec.setAttribute('data-unacked', String(r.unacked || 0));
    const ul = $('alarm-list');
    clear(ul);
    for (const a of r.alarms || []) {
      const when = new Date(a.since * 1000).toISOString().substring(11, 19);
      ul.appendChild(el('li', {'data-alarm': a.id, 'data-acked': String(a.acked),
                               'data-active': String(a.active)},
                        when + ' ' + a.text + (a.active ? '' : ' (cleared)') +
                        (a.acked ? ' — acknowledged' : '')));
    }
    if (!(r.alarms || []).length) ul.appendChild(el('li', {'class': 'none'}, 'no alarms'));
  }

  function renderSession(r) {
    const s = r.session || {};
    const posture = s.posture || 0, of = s.of || 0;
    const line = $('session-line');
    line.setAttribute('data-posture', String(posture));
    line.setAttribute('data-of', String(of));
    line.setAttribute('data-session-state', s.state || '');
    line.textContent = (s.name ? s.name + ': ' : '') + (s.status || s.state || 'idle') +
        (of ? ' — posture ' + posture + ' of ' + of : '');
    $('session-bar').style.width = (of ? Math.min(100, 100 * posture / of) : 0) + '%';
    const v = $('session-verdict');
    v.setAttribute('data-verdict', s.verdict || '');
    const reasons = [];
    if (s.reason) reasons.push(s.reason);
    if (s.tmi_rmse_nT && s.tmi_rmse_nT.length)
      reasons.push('TMI RMSE per sensor ' + s.tmi_rmse_nT.map(x => fix(x, 2)).join(', ') + ' nT');
    v.textContent = s.verdict ? 'verdict: ' + s.verdict + ' (' + (s.calibration_id || '') +
        (s.method ? ', ' + s.method : '') + ')' + (reasons.length ? ': ' + reasons.join('; ') : '')
        : (s.calibration ? 'calibration in force: ' + s.calibration : 'no calibration in force') +
          (s.reason ? ' — ' + s.reason : '');
    const rep = $('session-report');
    clear(rep);
    if (state.reports && s.name) {
      rep.appendChild(el('a', {href: '/sessions/' + encodeURIComponent(s.name) + '/report.html'},
                         'report of session ' + s.name));
    }
    $('start-session').hidden = !state.control;
    const c = r.control;
    $('control-reply').textContent = c ? (c['class'] === 'ERROR' ? 'daemon: ' + c.message :
                                          'daemon: ' + (c.result || JSON.stringify(c))) : '';
  }

  function polyline(points, x, y, color, width) {
    return sv('polyline', {points: points.map(p => x(p[0]).toFixed(1) + ',' + y(p[1]).toFixed(1)).join(' '),
                           fill: 'none', stroke: color, 'stroke-width': width,
                           'stroke-linejoin': 'round'});
  }

  function range(values) {
    let lo = Infinity, hi = -Infinity;
    for (const v of values) { if (v < lo) lo = v; if (v > hi) hi = v; }
    if (!isFinite(lo)) return [0, 1];
    if (hi - lo < 1e-9) { lo -= 0.5; hi += 0.5; }
    const pad = (hi - lo) * 0.08;
    return [lo - pad, hi + pad];
  }

  function renderChart(r) {
    const svg = $('chart');
    clear(svg);
    const W = 640, H = 240, L = 64, R = 64, T = 10, B = 24;
    svg.appendChild(sv('rect', {x: L, y: T, width: W - L - R, height: H - T - B,
                                fill: '#fbfbfd', stroke: '#ccd'}));
    const span = r.chart ? r.chart.window_s : 300;
    const t1 = state.time, t0 = t1 - span;
    const x = t => L + (W - L - R) * (t - t0) / span;
    for (let s = 0; s <= span; s += 60) {
      svg.appendChild(sv('text', {x: x(t0 + s) - 8, y: H - 6}, '−' + Math.round((span - s) / 60) + ' min'));
    }
    const series = [['tmi', '#1c7ed6', L - 4, 'end'], ['invariant', '#d9480f', W - R + 4, 'start']];
    for (const [name, color, tx, anchor] of series) {
      const pts = ((r.chart || {})[name] || []).filter(p => p[0] >= t0);
      if (!pts.length) continue;
      const [lo, hi] = range(pts.map(p => p[1]));
      const y = v => T + (H - T - B) * (1 - (v - lo) / (hi - lo));
      svg.appendChild(polyline(pts, x, y, color, 2));
      svg.appendChild(sv('text', {x: tx, y: T + 10, 'text-anchor': anchor, fill: color}, fix(hi, 1)));
      svg.appendChild(sv('text', {x: tx, y: H - B, 'text-anchor': anchor, fill: color}, fix(lo, 1)));
    }
  }

  function renderMap(r) {
    const svg = $('map');
    clear(svg);
    const S = 420, P = 30;
    svg.appendChild(sv('rect', {x: 0, y: 0, width: S, height: S, fill: '#fbfbfd', stroke: '#ccd'}));
    const track = r.track || [];
    const targets = (r.targets || []).filter(t => typeof t.east_m === 'number');
    const xs = track.map(p => p[0]).concat(targets.map(t => t.east_m));
    const ys = track.map(p => p[1]).concat(targets.map(t => t.north_m));
    if (!xs.length) {
      svg.appendChild(sv('text', {x: S / 2, y: S / 2, 'text-anchor': 'middle'}, 'no position yet'));
      return;
    }
    const cx = (Math.min(...xs) + Math.max(...xs)) / 2, cy = (Math.min(...ys) + Math.max(...ys)) / 2;
    const half = Math.max(2, (Math.max(...xs) - Math.min(...xs)) / 2, (Math.max(...ys) - Math.min(...ys)) / 2) * 1.1;
    const k = (S / 2 - P) / half;  // px per metre, the same both ways
    const X = e => S / 2 + (e - cx) * k, Y = n => S / 2 - (n - cy) * k;
    // A scale bar of a round length.
    const steps = [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000];
    const bar = steps.find(s => s * k >= 60) || 1000;
    svg.appendChild(sv('line', {x1: 12, y1: S - 12, x2: 12 + bar * k, y2: S - 12, stroke: '#333', 'stroke-width': 2}));
    svg.appendChild(sv('text', {x: 12, y: S - 18}, bar + ' m'));
    svg.appendChild(sv('text', {x: S - 18, y: 16}, 'N ↑'));
    if (track.length > 1) svg.appendChild(polyline(track, X, Y, '#2b8a3e', 2.5));
    const last = track[track.length - 1];
    if (last) svg.appendChild(sv('circle', {cx: X(last[0]), cy: Y(last[1]), r: 5, fill: '#20242c'}));
    for (const t of targets) {
      const g = sv('g', {'data-target': String(t.id)});
      g.appendChild(sv('ellipse', {cx: X(t.east_m), cy: Y(t.north_m),
                                   rx: Math.max(6, 2 * (t.sigma_east_m || 0) * k),
                                   ry: Math.max(6, 2 * (t.sigma_north_m || 0) * k),
                                   fill: '#a61e4d', stroke: '#a61e4d'}));
      g.appendChild(sv('text', {x: X(t.east_m) + 9, y: Y(t.north_m) - 8},
                       'T' + t.id + ' ' + fix(t.depth_m, 2) + ' m ±' + fix(t.sigma_depth_m, 3)));
      svg.appendChild(g);
    }
  }

  function renderTargets(r) {
    const body = $('targets').tBodies[0];
    clear(body);
    for (const t of r.targets || []) {
      const tr = el('tr', {'data-target': String(t.id)});
      const cells = [t.id, (t.time || '').replace('T', ' ').replace('Z', ''), fix(t.east_m, 2),
                     fix(t.north_m, 2), fix(t.depth_m, 2),
                     fix(t.sigma_east_m, 3) + ' / ' + fix(t.sigma_north_m, 3) + ' / ' + fix(t.sigma_depth_m, 3),
                     fix(t.snr, 1), t.passes];
      for (const c of cells) tr.appendChild(el('td', {}, String(c)));
      body.appendChild(tr);
    }
  }

  function render() {
    if (!state) return;
    $('source').textContent = (state.mode === 'mqtt' ? 'every rig on ' : 'rig at ') + state.source;
    const r = pickRig();
    selected = r ? r.rig : null;
    renderRigs();
    if (!r) return;
    renderAlarms(r);
    renderBoard(r);
    renderSession(r);
    renderChart(r);
    renderMap(r);
    renderTargets(r);
  }

  function post(path) {
    return fetch(path + '?rig=' + encodeURIComponent(selected || ''),
                 {method: 'POST', credentials: 'same-origin'})
        .then(res => res.json().then(j => ({ok: res.ok, j: j})))
        .catch(() => ({ok: false, j: {error: 'the console did not answer'}}));
  }
  $('ack').addEventListener('click', () => { post('/api/ack'); });
  $('start-session').addEventListener('click', () => {
    if (!window.confirm('Start the configured calibration session now? The platform will turn.')) return;
    post('/api/start-session').then(x => {
      $('control-reply').textContent = x.ok ? 'sent to the daemon' : (x.j.error || 'refused');
    });
  });
  window.addEventListener('hashchange', render);

  render();
  if (window.EventSource) {
    const live = $('live');
    const es = new EventSource('/events');
    es.onopen = () => { live.textContent = 'live'; live.setAttribute('data-live', 'live'); };
    es.onerror = () => { live.textContent = 'reconnecting…'; live.setAttribute('data-live', 'down'); };
    es.onmessage = ev => { state = JSON.parse(ev.data); render(); };
  }
})();
