// showme's page: one WebSocket to the server (agent/web/server.py), one dialogue session per tab.
// Messages in and out are JSON ({"op": ...} to the server, {"type": ...} from it); binary frames
// are push-to-talk audio going out (s16le, 16 kHz) and the agent's spoken replies coming in (WAV).

const $ = (id) => document.getElementById(id);
const canvas = $("table");
const ctx2d = canvas.getContext("2d");

const STATE_WORDS = {
  idle: "Waiting for you",
  await_demo: "Waiting for your demonstration",
  recording: "Watching your demonstration",
  verifying: "A question for you",
  performing: "Performing",
};

// Everything the page knows; tests read it as window.showme.
const app = {
  ws: null, connected: false, sessionId: null,
  status: { agent: false, sim: false, asr: false, tts: false, notes: [] },
  table: [1.2, 0.9],
  frame: null,            // the live pose frame
  shown: null,            // the frame drawn (live, or a performance being played)
  state: "idle",
  expects: "none",
  recording: false,
  trail: {},              // object id -> [[x, y], ...] while recording or playing
  held: null,             // block id being dragged
  pointer: null,          // {id, x, y} while the pointer is down on a block
  performance: [],        // the last performance's frames
  playing: null,          // "performing" | "replaying" | "showing" | null
  understood: null,       // the last typed (or sent) demonstration's key frames, as the agent understood them
  setup: null,            // where the typed demonstration under way begins ("it starts to the north of ..."), held on the table
  turns: [],              // [{who, text, act, expects}]
  question: null,         // the open question's object (docs/api.md): kind pattern | group | which, parts
  picked: [],             // of a "which" question: the 0-based parts clicked as wrong
  heard: [],              // [{text, final}]: what speech recognition made of the talk button
  played: 0,              // spoken replies played
  cut: 0,                 // spoken replies stopped or dropped because the person began to talk
  speechQueue: [],
  speaking: null,         // the Audio element playing a reply
  talking: false,
  talks: [],              // the last push-to-talks: {n, waited, openMs, chunks, samples, peak, sumSq} of what was sent
  notices: [],
  knows: null,
};
window.showme = app;

// --- the connection --------------------------------------------------------------------------

let retryMs = 500;
function connect() {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  // a reload (or a dropped connection) takes up this tab's conversation again
  const token = sessionStorage.getItem("showme-resume");
  const ws = new WebSocket(`${proto}//${location.host}/ws${token ? `?resume=${encodeURIComponent(token)}` : ""}`);
  ws.binaryType = "arraybuffer";
  app.ws = ws;
  ws.onopen = () => {
    app.connected = true; retryMs = 500;
    // the server replays the conversation when it takes this tab's up again; a new one starts empty
    app.turns = []; app.expects = "none"; app.state = "idle"; app.question = null; app.picked = []; whichLi = null;
    for (const li of [...$("log").children].slice(1)) li.remove();
    render();
  };
  ws.onclose = () => {
    app.connected = false; app.sessionId = null;
    app.status = { agent: false, sim: false, asr: false, tts: false,
      notes: ["The page lost its connection to the showme server. Trying again…"] };
    render();
    setTimeout(connect, retryMs);
    retryMs = Math.min(retryMs * 2, 8000);
  };
  ws.onmessage = (e) => {
    if (typeof e.data === "string") receive(JSON.parse(e.data));
    else speak(e.data);
  };
}

function send(msg) {
  if (app.ws && app.ws.readyState === WebSocket.OPEN) app.ws.send(JSON.stringify(msg));
}

function receive(msg) {
  switch (msg.type) {
    case "status":
      // what it learned before this page opened (or while the agent was away)
      if (msg.agent && !(app.status && app.status.agent)) askKnows();
      app.status = msg; renderPeers(); renderNotes(); break;
    case "session":
      if (app.sessionId && app.sessionId !== msg.session_id) addEvent("A new conversation started.");
      app.sessionId = msg.session_id;
      if (msg.token) sessionStorage.setItem("showme-resume", msg.token);
      break;
    case "table": app.table = msg.size; break;
    case "poses":
      app.frame = msg.frame;
      if (!app.playing && !app.setup) { app.shown = msg.frame; if (app.recording) extendTrail(msg.frame); }
      break;
    case "turn": onTurn(msg); break;
    case "state":
      app.state = msg.state;
      if (!["await_demo", "recording"].includes(msg.state)) unhold();  // the lesson moved on (or was cancelled)
      break;
    case "input": addTurn("user", msg.text, { spoken: msg.modality === "speech" }); hideHeard(); break;
    case "partial": app.heard.push({ text: msg.text, final: false }); showHeard(msg.text, false); break;
    case "transcript": app.heard.push({ text: msg.text, final: true }); showHeard(msg.text, true); break;
    case "recording": app.recording = msg.on; if (msg.on) { app.trail = {}; unhold(); } break;
    case "demonstrated":
      addEvent(`You showed ${msg.seconds.toFixed(1)} s of motion (${msg.n_frames} frames).`); break;
    case "held": app.held = msg.obj; break;
    case "performance":
      app.performance = msg.frames;
      if (!msg.quiet) play(msg.fresh ? "performing" : "replaying");
      break;
    case "shown":  // typed moves (or a recording sent from elsewhere), as the agent understood them
      app.understood = msg.frames;
      app.setup = null;  // the demonstration itself begins where the setup put the blocks
      play("showing", msg.frames);
      break;
    case "setup":  // "first put the red block to the north of the blue block": the table as the demonstration begins
      app.setup = msg.placed.length ? msg.frame : null;
      app.trail = {};
      if (!app.playing) app.shown = app.setup || app.frame || app.shown;
      break;
    case "knows": app.knows = msg; renderKnows(); break;
    case "notice": notice(msg.text); break;
  }
  render();
}

function onTurn(turn) {
  const q = turn.question || null;
  if (turn.text) {
    addTurn("agent", turn.text, { question: turn.expects === "yes_no" || (q && q.kind === "which"),
      done: turn.act === "perform_done", parts: q && q.parts && q.parts.length ? q : null });
  }
  app.expects = turn.expects;
  if (turn.expects === "demonstration") toldNotWatching = false;
  if (q !== app.question) { app.question = q; app.picked = []; renderWhich(); }
  // what it knows changes when it learns, and on "forget around" (an inform that ends the reply)
  if (turn.act === "perform_done" || turn.act === "ask_confirm" || turn.act === "explain" ||
      (turn.act === "inform" && turn.expects !== "none")) askKnows();
}

// --- the conversation ------------------------------------------------------------------------

function addTurn(who, text, opts = {}) {
  app.turns.push({ who, text, ...opts, parts: opts.parts ? opts.parts.parts : undefined });
  const li = document.createElement("li");
  li.className = who + (opts.question ? " question" : "") + (opts.done ? " done" : "") + (opts.spoken ? " spoken" : "");
  const name = document.createElement("span");
  name.className = "who";
  name.textContent = who === "agent" ? "showme" : "you";
  li.append(name);
  if (opts.parts) {
    li.append(...questionParts(text, opts.parts));
    if (opts.parts.kind === "which") { if (whichLi) whichLi.classList.remove("open"); whichLi = li; }
  }
  else li.append(document.createTextNode(text));
  $("log").append(li);
  li.scrollIntoView({ block: "nearest" });
}

// A grouped question ("So around means: A, and B. Is that right?") or its follow-up ("Which part is
// wrong? 1: A; 2: B. Say the numbers ...") shown as its lead, the parts as a list, and its last sentence.
function questionParts(text, q) {
  const which = q.kind === "which";
  const lead = which ? text.slice(0, text.indexOf("?") + 1) : text.slice(0, text.indexOf(": ") + 1);
  const end = text.slice(text.lastIndexOf(". ") + 2);
  const shaped = lead && end && end !== text && (which ? text.startsWith("Which") : end.endsWith("?"));
  const list = document.createElement(which ? "ol" : "ul");
  list.className = "parts";
  for (const part of q.parts) {
    const item = document.createElement("li");
    item.textContent = part;
    list.append(item);
  }
  if (!shaped) return [document.createTextNode(text), list];  // another wording: all of it, then the parts
  const tail = document.createElement("span");
  tail.className = "parts-end";
  tail.textContent = end;
  return [document.createTextNode(lead), list, tail];
}

// "2", "1 and 3", "1, 2 and 4": what the "which" panel sends for the parts clicked (nlu/parts.py reads it)
function numbersInWords(picked) {
  const n = [...picked].sort((a, b) => a - b).map((k) => String(k + 1));
  return n.length < 2 ? n.join("") : `${n.slice(0, -1).join(", ")} and ${n[n.length - 1]}`;
}

function renderWhich() {
  const box = $("which-parts");
  box.replaceChildren();
  const q = app.question;
  if (!q || q.kind !== "which") return;
  q.parts.forEach((part, k) => {
    const b = document.createElement("button");
    b.type = "button";
    b.className = "btn part";
    b.dataset.part = String(k + 1);
    b.setAttribute("aria-pressed", "false");
    const num = document.createElement("span");
    num.className = "num";
    num.textContent = String(k + 1);
    b.append(num, document.createTextNode(part));
    b.addEventListener("click", () => {
      app.picked = app.picked.includes(k) ? app.picked.filter((j) => j !== k) : [...app.picked, k];
      render();
    });
    box.append(b);
  });
}

$("which-send").addEventListener("click", () => {
  if (app.picked.length) say(numbersInWords(app.picked));
});

let whichLi = null;  // the bubble of the last "which part is wrong?": its list folds while the panel shows the parts

function addEvent(text) {
  const li = document.createElement("li");
  li.className = "event";
  li.textContent = text;
  $("log").append(li);
  li.scrollIntoView({ block: "nearest" });
}

function notice(text) {
  app.notices.push(text);
  addEvent(text);
}

function showHeard(text, final) {
  const el = $("heard");
  el.hidden = !text;
  el.textContent = text ? (final ? `Heard: “${text}”` : `Hearing: ${text}…`) : "";
}
function hideHeard() { $("heard").hidden = true; }

function say(text) {
  text = text.trim();
  if (!text) return;
  send({ op: "say", text });
}

$("say").addEventListener("submit", (e) => {
  e.preventDefault();
  say($("text").value);
  $("text").value = "";
});
for (const b of document.querySelectorAll("#answers button, #which button[data-say]")) {
  b.addEventListener("click", () => say(b.dataset.say));
}

// --- spoken replies -------------------------------------------------------------------------------

function speak(buffer) {
  if (!$("speak").checked) return;
  // While the person holds the talk button the agent does not talk over them (and its voice
  // does not reach their microphone): a reply that arrives then is shown, not played.
  if (app.talking) { app.cut += 1; return; }
  app.speechQueue.push(new Blob([buffer], { type: "audio/wav" }));
  if (app.speechQueue.length === 1) playNext();
}

function quiet() {
  // Barge-in: the person begins to talk, so the agent stops speaking and drops what it had queued.
  const audio = app.speaking;
  const n = app.speechQueue.length;
  app.speechQueue = [];
  app.speaking = null;
  if (audio) { audio.pause(); URL.revokeObjectURL(audio.src); }
  app.cut += n;
}

function playNext() {
  const blob = app.speechQueue[0];
  if (!blob) return;
  const url = URL.createObjectURL(blob);
  const audio = new Audio(url);
  app.speaking = audio;
  const next = () => {
    URL.revokeObjectURL(url);
    if (app.speaking !== audio) return;  // stopped by quiet()
    app.speaking = null; app.speechQueue.shift(); playNext();
  };
  audio.onended = () => { app.played += 1; next(); };
  audio.onerror = next;
  audio.play().catch(next);
}

// --- push-to-talk ---------------------------------------------------------------------------------

let mic = null;
let talks = 0;
let stopping = null;  // the last talk being closed (its flush, "mic off", tracks and context)
let opening = false;  // a press is opening the microphone (a press meanwhile takes that one up)
async function startTalk() {
  if (app.talking || !app.status.asr || !app.sessionId) return;
  app.talking = true;
  quiet();
  render();
  if (opening) return;
  opening = true;
  const t0 = performance.now();
  const n = ++talks;
  const talk = { n, waited: !!stopping, openMs: null, chunks: 0, samples: 0, peak: 0, sumSq: 0 };
  app.talks = [...app.talks.slice(-19), talk];
  try {
    // A press soon after a release waits until the last talk is closed: otherwise its late "mic off"
    // would end this one's stream, and the browser would hand this press the device still open
    // for the last one (Chromium's file-fed fake microphone then gives silence).
    if (stopping) await stopping;
    const stream = await navigator.mediaDevices.getUserMedia({
      audio: { channelCount: 1, echoCancellation: true, noiseSuppression: false, autoGainControl: false } });
    const audioCtx = new AudioContext({ sampleRate: 16000 });
    await audioCtx.audioWorklet.addModule("/static/mic-worklet.js");
    const source = audioCtx.createMediaStreamSource(stream);
    const node = new AudioWorkletNode(audioCtx, "pcm16-chunker");
    const m = { n, stream, audioCtx, node, flushed: null };
    send({ op: "mic", on: true, talk: n });
    node.port.onmessage = (e) => {
      if (e.data === "flushed") return m.flushed && m.flushed();
      const pcm = new Int16Array(e.data);
      talk.chunks += 1; talk.samples += pcm.length;
      for (const v of pcm) { talk.sumSq += v * v; if (Math.abs(v) > talk.peak) talk.peak = Math.abs(v); }
      if (app.ws && app.ws.readyState === WebSocket.OPEN) app.ws.send(e.data);
    };
    source.connect(node);
    node.connect(audioCtx.destination);  // pulled by the graph; the node outputs silence
    talk.openMs = Math.round(performance.now() - t0);
    mic = m;
    if (!app.talking) await stopTalk();  // let go while the microphone was opening
  } catch (err) {
    app.talking = false;
    notice(`The microphone could not be opened: ${err.message || err}.`);
  } finally {
    opening = false;
  }
  render();
}

function stopTalk() {
  app.talking = false;
  render();
  const m = mic;
  if (!m) return stopping || Promise.resolve();
  mic = null;
  const closing = (async () => {
    // the worklet's last part-chunk, then "mic off" (after every chunk on the socket)
    await new Promise((resolve) => { m.flushed = resolve; m.node.port.postMessage("flush"); setTimeout(resolve, 500); });
    send({ op: "mic", on: false, talk: m.n });
    m.stream.getTracks().forEach((t) => t.stop());
    await m.audioCtx.close();
  })();
  const done = closing.catch(() => {}).finally(() => { if (stopping === done) stopping = null; });
  stopping = done;
  return done;
}

const talk = $("talk");
talk.addEventListener("pointerdown", (e) => { e.preventDefault(); talk.setPointerCapture(e.pointerId); startTalk(); });
talk.addEventListener("pointerup", () => stopTalk());
talk.addEventListener("pointercancel", () => stopTalk());
document.addEventListener("keydown", (e) => {
  if (e.code === "Space" && !e.repeat && document.activeElement !== $("text")) { e.preventDefault(); startTalk(); }
});
document.addEventListener("keyup", (e) => {
  if (e.code === "Space" && document.activeElement !== $("text")) { e.preventDefault(); stopTalk(); }
});

// --- demonstrating --------------------------------------------------------------------------------

$("demo").addEventListener("click", () => {
  send({ op: "record", on: !app.recording });
});
$("replay").addEventListener("click", () => send({ op: "replay" }));

function extendTrail(frame) {
  for (const o of frame.objects) {
    const t = app.trail[o.id] || (app.trail[o.id] = []);
    const last = t[t.length - 1];
    if (!last || Math.hypot(o.x - last[0], o.y - last[1]) > 0.002) t.push([o.x, o.y]);
  }
}

// --- the table: drawing -----------------------------------------------------------------------------

function view() {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth || 720;
  const h = Math.round(w * 0.75);
  if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
  }
  const [tw, th] = app.table;
  const margin = 26 * dpr;
  const scale = Math.min((canvas.width - 2 * margin) / tw, (canvas.height - 2 * margin) / th);
  return { dpr, scale, cx: canvas.width / 2, cy: canvas.height / 2, tw, th };
}

function toCanvas(v, x, y) { return [v.cx + x * v.scale, v.cy - y * v.scale]; }
function toTable(v, px, py) { return [(px - v.cx) / v.scale, (v.cy - py) / v.scale]; }

function shade(hex, f) {
  const n = parseInt(hex.slice(1), 16);
  const c = [(n >> 16) & 255, (n >> 8) & 255, n & 255].map((x) => Math.round(f < 0 ? x * (1 + f) : x + (255 - x) * f));
  return `rgb(${c.join(",")})`;
}

function draw() {
  const v = view();
  const g = ctx2d;
  g.setTransform(1, 0, 0, 1, 0, 0);
  g.clearRect(0, 0, canvas.width, canvas.height);
  // the table top
  const [x0, y0] = toCanvas(v, -v.tw / 2, v.th / 2);
  const W = v.tw * v.scale, H = v.th * v.scale;
  g.save();
  g.shadowColor = "rgba(60, 40, 10, 0.25)"; g.shadowBlur = 14 * v.dpr; g.shadowOffsetY = 4 * v.dpr;
  g.fillStyle = "#dcc39c";
  roundRect(g, x0, y0, W, H, 10 * v.dpr); g.fill();
  g.restore();
  g.save();
  roundRect(g, x0, y0, W, H, 10 * v.dpr); g.clip();
  const grad = g.createLinearGradient(x0, y0, x0 + W, y0 + H);
  grad.addColorStop(0, "#e3cba6"); grad.addColorStop(1, "#d4b68a");
  g.fillStyle = grad; g.fillRect(x0, y0, W, H);
  // a 10 cm grid
  g.strokeStyle = "rgba(120, 90, 50, 0.14)"; g.lineWidth = 1 * v.dpr;
  for (let x = -Math.floor(v.tw / 2 / 0.1) * 0.1; x <= v.tw / 2 + 1e-9; x += 0.1) {
    const [px] = toCanvas(v, x, 0); g.beginPath(); g.moveTo(px, y0); g.lineTo(px, y0 + H); g.stroke();
  }
  for (let y = -Math.floor(v.th / 2 / 0.1) * 0.1; y <= v.th / 2 + 1e-9; y += 0.1) {
    const [, py] = toCanvas(v, 0, y); g.beginPath(); g.moveTo(x0, py); g.lineTo(x0 + W, py); g.stroke();
  }
  g.restore();
  g.strokeStyle = "#b8915f"; g.lineWidth = 2 * v.dpr;
  roundRect(g, x0, y0, W, H, 10 * v.dpr); g.stroke();
  // north
  g.fillStyle = "rgba(80, 60, 30, 0.55)"; g.font = `${12 * v.dpr}px system-ui, sans-serif`;
  g.textAlign = "center"; g.fillText("N ↑", x0 + W - 22 * v.dpr, y0 + 18 * v.dpr);

  const frame = app.shown;
  if (!frame) return;
  // trails: what moved while recording or in the performance being played
  for (const [id, pts] of Object.entries(app.trail)) {
    if (pts.length < 2) continue;
    const o = frame.objects.find((b) => b.id === id);
    g.strokeStyle = o ? o.rgb : "#555"; g.globalAlpha = 0.55; g.lineWidth = 3 * v.dpr;
    g.setLineDash(app.playing ? [8 * v.dpr, 6 * v.dpr] : []);
    g.beginPath();
    pts.forEach(([x, y], i) => { const [px, py] = toCanvas(v, x, y); if (i) g.lineTo(px, py); else g.moveTo(px, py); });
    g.stroke(); g.setLineDash([]); g.globalAlpha = 1;
  }
  for (const o of [...frame.objects].sort((a, b) => a.z - b.z)) {
    const [px, py] = toCanvas(v, o.x, o.y);
    const s = o.size * v.scale;
    // a block whose turn is unknown (yaw null: a tracker that saw where it is, not how it is
    // turned) is drawn as a disc marked "?", not as a square at some turn it may not have
    const turned = turnKnown(o);
    g.save();
    g.translate(px, py); if (turned) g.rotate(-o.yaw);
    g.shadowColor = "rgba(40, 25, 5, 0.35)"; g.shadowBlur = 6 * v.dpr; g.shadowOffsetX = 2 * v.dpr; g.shadowOffsetY = 3 * v.dpr;
    const face = g.createLinearGradient(-s / 2, -s / 2, s / 2, s / 2);
    face.addColorStop(0, shade(o.rgb, 0.18)); face.addColorStop(1, shade(o.rgb, -0.12));
    g.fillStyle = face;
    const outline = (grow) => {
      if (turned) roundRect(g, -s / 2 - grow, -s / 2 - grow, s + 2 * grow, s + 2 * grow, 3 * v.dpr + grow / 2);
      else { g.beginPath(); g.arc(0, 0, s / 2 + grow, 0, 2 * Math.PI); }
    };
    outline(0); g.fill();
    g.shadowColor = "transparent";
    g.strokeStyle = shade(o.rgb, -0.35); g.lineWidth = 1.5 * v.dpr; g.stroke();
    g.fillStyle = "rgba(255, 255, 255, 0.75)";
    if (turned) {
      // a notch on the block's east face shows how it is turned
      g.fillRect(s / 2 - 0.2 * s, -0.08 * s, 0.14 * s, 0.16 * s);
    } else {
      g.font = `bold ${0.45 * s}px system-ui, sans-serif`; g.textAlign = "center"; g.textBaseline = "middle";
      g.fillText("?", 0, 0);
    }
    if (o.id === app.held || (app.pointer && app.pointer.id === o.id)) {
      g.strokeStyle = "#ffffff"; g.lineWidth = 3 * v.dpr;
      outline(4 * v.dpr); g.stroke();
    }
    g.restore();
  }
}

// Whether a block's pose says how it is turned (scene/poses: yaw null when it does not).
function turnKnown(o) { return typeof o.yaw === "number" && Number.isFinite(o.yaw); }

function roundRect(g, x, y, w, h, r) {
  g.beginPath();
  g.moveTo(x + r, y); g.arcTo(x + w, y, x + w, y + h, r); g.arcTo(x + w, y + h, x, y + h, r);
  g.arcTo(x, y + h, x, y, r); g.arcTo(x, y, x + w, y, r); g.closePath();
}

// --- the table: dragging a block ----------------------------------------------------------------

// The block under the table point (x, y), within `slack` metres of its edge, and the point on its
// top face nearest to (x, y) (what the simulator's ray from above must hit).
function blockAt(x, y, slack = 0.008) {
  if (!app.shown) return null;
  for (const o of [...app.shown.objects].sort((a, b) => b.z - a.z)) {
    const dx = x - o.x, dy = y - o.y;
    const half = o.size / 2;
    if (!turnKnown(o)) {  // drawn as a disc: grabbed within it, at a point inside it
      const r = Math.hypot(dx, dy);
      if (r > half + slack) continue;
      const k = r > 0.8 * half ? 0.8 * half / r : 1;
      return { block: o, at: [o.x + dx * k, o.y + dy * k] };
    }
    const c = Math.cos(-o.yaw), s = Math.sin(-o.yaw);
    const lx = dx * c - dy * s, ly = dx * s + dy * c;
    if (Math.abs(lx) <= half + slack && Math.abs(ly) <= half + slack) {
      const cx = Math.max(-0.8 * half, Math.min(0.8 * half, lx)), cy = Math.max(-0.8 * half, Math.min(0.8 * half, ly));
      const cb = Math.cos(o.yaw), sb = Math.sin(o.yaw);
      return { block: o, at: [o.x + cx * cb - cy * sb, o.y + cx * sb + cy * cb] };
    }
  }
  return null;
}

function pointerTable(e) {
  const rect = canvas.getBoundingClientRect();
  const v = view();
  const px = (e.clientX - rect.left) * (canvas.width / rect.width);
  const py = (e.clientY - rect.top) * (canvas.height / rect.height);
  return toTable(v, px, py);
}

let moveQueued = null;
canvas.addEventListener("pointerdown", (e) => {
  if (app.playing || app.state === "performing" || !app.status.sim || app.status.teacher === false) return;
  const [x, y] = pointerTable(e);
  if (app.setup) { unhold(); render(); return; }  // the blocks where they really stand, before one is grabbed
  const hit = blockAt(x, y, e.pointerType === "touch" ? 0.03 : 0.008);  // fingers are wider than blocks
  if (!hit) return;
  e.preventDefault();
  canvas.setPointerCapture(e.pointerId);
  canvas.classList.add("grabbing");
  app.pointer = { id: hit.block.id, x, y };
  send({ op: "drag", kind: "press", x: hit.at[0], y: hit.at[1] });
  render();
});
canvas.addEventListener("pointermove", (e) => {
  if (!app.pointer) {
    const [x, y] = pointerTable(e);
    canvas.style.cursor = blockAt(x, y) ? "grab" : "default";
    return;
  }
  const [x, y] = pointerTable(e);
  app.pointer.x = x; app.pointer.y = y;
  if (!moveQueued) {
    moveQueued = requestAnimationFrame(() => {
      moveQueued = null;
      if (app.pointer) send({ op: "drag", kind: "move", x: app.pointer.x, y: app.pointer.y });
    });
  }
});
let toldNotWatching = false;  // said once per request for a demonstration
function release(e) {
  if (!app.pointer) return;
  const [x, y] = pointerTable(e);
  app.pointer = null;
  canvas.classList.remove("grabbing");
  send({ op: "drag", kind: "release", x, y });
  // a drag outside Show me ... Done only sets the scene up; a newcomer who meant it as the
  // demonstration would otherwise wait for an answer that never comes
  if (app.expects === "demonstration" && !app.recording && !toldNotWatching) {
    toldNotWatching = true;
    addEvent("That moved the block, but it was not recorded as a demonstration: press Show me, " +
             "drag the block, then press Done.");
  }
  render();
}
canvas.addEventListener("pointerup", release);
canvas.addEventListener("pointercancel", release);

// --- playing a performance ---------------------------------------------------------------------------

function play(how, frames = app.performance) {
  if (!frames || !frames.length) return;
  app.playing = how;
  app.trail = {};
  const t0 = frames[0].t;
  const start = performance.now();
  let i = 0;
  const step = () => {
    const now = (performance.now() - start) / 1000;
    while (i < frames.length - 1 && frames[i + 1].t - t0 <= now) i++;
    app.shown = between(frames[i], frames[i + 1], now - (frames[i].t - t0));
    extendTrail(app.shown);
    render();
    if (i < frames.length - 1) requestAnimationFrame(step);
    else setTimeout(() => { app.playing = null; app.shown = app.frame || app.shown; render(); }, 1200);
  };
  requestAnimationFrame(step);
}

function unhold() {
  // the table live again: the setup's picture of where a typed demonstration begins is let go
  if (!app.setup) return;
  app.setup = null;
  if (!app.playing) app.shown = app.frame || app.shown;
}

function between(a, b, dt) {
  // the frame dt seconds after a, on the way to b (key frames of a demonstration are far apart)
  if (!b || b.t <= a.t || dt <= 0) return a;
  const u = Math.min(1, dt / (b.t - a.t));
  const next = Object.fromEntries(b.objects.map(o => [o.id, o]));
  return { ...a, objects: a.objects.map(o => {
    const q = next[o.id];
    return q ? { ...o, x: o.x + (q.x - o.x) * u, y: o.y + (q.y - o.y) * u } : o;
  }) };
}

// --- what it knows --------------------------------------------------------------------------------------

function askKnows() { send({ op: "knows" }); }
$("knows").addEventListener("click", askKnows);

const SEG_COLOURS = ["#4e79a7", "#f28e2b", "#59a14f", "#e15759", "#76b7b2", "#edc948", "#b07aa1", "#ff9da7", "#9c755f"];

function renderKnows() {
  const list = $("concepts");
  list.replaceChildren();
  const concepts = (app.knows && app.knows.concepts) || [];
  if (!concepts.length) {
    const li = document.createElement("li"); li.className = "empty"; li.textContent = "Nothing learned yet.";
    list.append(li);
  }
  for (const c of concepts) {
    const li = document.createElement("li");
    const name = document.createElement("span"); name.className = "name"; name.textContent = c.title || c.name;
    li.append(name);
    if (c.parent) {
      const p = document.createElement("span"); p.className = "parent"; p.textContent = `a kind of ${c.parent_title || c.parent}`;
      li.append(p);
    }
    const ex = document.createElement("div"); ex.className = "explanation"; ex.textContent = c.explanation;
    li.append(ex);
    list.append(li);
  }
  renderTimeline(app.knows && app.knows.timeline);
}

function svg(tag, attrs, text) {
  const el = document.createElementNS("http://www.w3.org/2000/svg", tag);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, v);
  if (text !== undefined) el.textContent = text;
  return el;
}

function renderTimeline(tl) {
  const box = $("timeline");
  box.replaceChildren();
  $("timeline-title").hidden = !tl;
  if (!tl) return;
  if (!tl.rows.length) {
    const p = document.createElement("p"); p.className = "empty";
    p.textContent = "None of its questions so far were about something that changes over time.";
    box.append(p);
    return;
  }
  const W = 1200, left = 8, right = 16, band = 24, rowH = 58, top = 8;
  const H = top + tl.rows.length * rowH + 30;
  const dur = Math.max(tl.duration, 0.1);
  const X = (t) => left + (t / dur) * (W - left - right);
  const root = svg("svg", { viewBox: `0 0 ${W} ${H}`, role: "img", "aria-label": "Timeline of the features its questions were about" });
  const defs = svg("defs", {});
  const pat = svg("pattern", { id: "unseen", width: 8, height: 8, patternUnits: "userSpaceOnUse", patternTransform: "rotate(45)" });
  pat.append(svg("rect", { width: 8, height: 8, fill: "#f1f1f1" }), svg("line", { x1: 0, y1: 0, x2: 0, y2: 8, stroke: "#cfcfcf", "stroke-width": 3 }));
  defs.append(pat); root.append(defs);
  tl.rows.forEach((row, r) => {
    const y = top + r * rowH;
    const extra = row.questions.length > 1 ? `  (and ${row.questions.length - 1} more about the same)` : "";
    root.append(svg("text", { x: left, y: y + 14, class: "row-title" }, row.title + extra));
    for (const seg of row.segments) {
      const x0 = X(seg.t0), x1 = Math.max(X(seg.t1), x0 + 2);
      const colour = seg.code < 0 ? "url(#unseen)" : SEG_COLOURS[seg.code % SEG_COLOURS.length];
      const rect = svg("rect", { x: x0, y: y + 22, width: x1 - x0, height: band, rx: 4,
        fill: colour, "fill-opacity": seg.code < 0 ? 1 : 0.32, stroke: seg.code < 0 ? "#d0d0d0" : colour });
      rect.append(svg("title", {}, `${seg.label} (${seg.t0.toFixed(1)}–${seg.t1.toFixed(1)} s)`));
      root.append(rect);
      if (x1 - x0 > seg.label.length * 6.4 + 10) {
        root.append(svg("text", { x: x0 + 6, y: y + 22 + band / 2 + 4, class: "seg-label" }, seg.label));
      }
    }
  });
  const axisY = top + tl.rows.length * rowH + 4;
  root.append(svg("line", { x1: left, y1: axisY, x2: W - right, y2: axisY, stroke: "#b9b9b9" }));
  const stepS = dur > 20 ? 5 : dur > 8 ? 2 : dur > 3 ? 1 : 0.5;
  for (let t = 0; t <= dur + 1e-9; t += stepS) {
    root.append(svg("line", { x1: X(t), y1: axisY, x2: X(t), y2: axisY + 5, stroke: "#b9b9b9" }));
    root.append(svg("text", { x: X(t), y: axisY + 18, class: "axis", "text-anchor": t === 0 ? "start" : "middle" },
      `${+t.toFixed(1)} s`));
  }
  box.append(root);
  if (tl.skipped && tl.skipped.length) {
    const p = document.createElement("p"); p.className = "empty";
    p.textContent = `Not drawn (about one move after another): ${tl.skipped.join(" ")}`;
    box.append(p);
  }
}

// --- the page around it --------------------------------------------------------------------------------

function renderPeers() {
  const who = $("who");
  who.hidden = !app.status.user;
  who.textContent = app.status.user ? `${app.status.user} (${app.status.teacher ? "teacher" : "user"})` : "";
  for (const el of document.querySelectorAll(".peer")) {
    const up = !!app.status[el.dataset.role];
    el.classList.toggle("up", up);
    el.classList.toggle("down", !up && (el.dataset.role === "agent" || el.dataset.role === "sim"));
  }
}

function renderNotes() {
  const box = $("notes");
  box.replaceChildren();
  for (const text of app.status.notes || []) {
    const div = document.createElement("div");
    div.className = "note" + (/agent is not|lost its connection/.test(text) ? " bad" : "");
    // `code` spans for commands
    text.split(/(`[^`]+`)/).forEach((part) => {
      if (part.startsWith("`")) { const c = document.createElement("code"); c.textContent = part.slice(1, -1); div.append(c); }
      else div.append(document.createTextNode(part));
    });
    box.append(div);
  }
}

function whichOpen() { return !!(app.question && app.question.kind === "which" && app.expects !== "none"); }

function mode() {
  if (app.recording) return ["demonstrating", "Demonstrating: drag a block, then press Done"];
  if (app.playing === "performing" || app.state === "performing") return ["performing", "Performing"];
  if (app.playing === "replaying") return ["replaying", "Replaying the last performance"];
  if (app.playing === "showing") return ["replaying", "Your demonstration, as I understood it"];
  if (app.setup) return ["replaying", "Where your demonstration begins"];
  if (app.expects === "yes_no" || whichOpen()) return ["asking", "A question for you"];
  return ["waiting", STATE_WORDS[app.state] || "Waiting for you"];
}

let drawQueued = false;
function render() {
  const [cls, words] = mode();
  const m = $("mode");
  m.className = `mode mode-${cls}`;
  m.textContent = words;
  app.mode = cls;
  const demo = $("demo");
  demo.classList.toggle("recording", app.recording);
  demo.classList.toggle("invite", app.expects === "demonstration" && !app.recording);
  demo.querySelector(".label").textContent = app.recording ? "Done" : "Show me";
  demo.disabled = !app.sessionId || !app.status.sim || app.status.teacher === false;
  canvas.classList.toggle("recording", app.recording);
  $("demo-info").textContent = app.recording
    ? "Recording: drag the block as you mean it, then press Done."
    : app.expects === "demonstration" ? "Press “Show me”, drag the block, then press Done."
    : app.status.teacher === false ? "You see the table; only a teacher can move the blocks."
    : !app.status.sim ? "The blocks cannot be moved here while the simulator is not running."
    : "Drag a block with the mouse or a finger to move it.";
  $("replay").disabled = !app.performance.length || !!app.playing;
  $("answers").hidden = app.expects !== "yes_no";
  const panel = !whichOpen();
  if (whichLi) whichLi.classList.toggle("open", !panel);
  if ($("which").hidden !== panel) {
    $("which").hidden = panel;
    const log = $("log");
    log.scrollTop = log.scrollHeight;  // the panel took (or gave back) room: the last turn stays in view
  }
  for (const b of $("which-parts").children) {
    const on = app.picked.includes(Number(b.dataset.part) - 1);
    b.classList.toggle("on", on);
    b.setAttribute("aria-pressed", String(on));
  }
  const send = $("which-send");
  send.disabled = !app.picked.length;
  send.textContent = app.picked.length
    ? `Send: ${app.picked.length === 1 ? "part" : "parts"} ${numbersInWords(app.picked)} ${app.picked.length === 1 ? "is" : "are"} wrong`
    : "Send (click the wrong parts first)";
  const tk = $("talk");
  tk.disabled = !app.status.asr || !app.sessionId;
  tk.classList.toggle("on", app.talking);
  tk.querySelector(".label").textContent = app.talking ? "Listening… let go to send" : "Hold to talk";
  tk.title = app.status.asr ? "Hold to talk (or hold the space bar)" : "Speech recognition is not running";
  // nothing speaks the replies without a speech synthesiser on the bus (showme web --no-voice)
  $("speak").disabled = !app.status.tts;
  $("speak").parentElement.title = app.status.tts ? "" : "Speech synthesis is not running";
  const hint = $("board-hint");
  const hintText = !app.connected ? "Connecting to the showme server…"
    : app.shown ? ""  // a table to show, from the simulator or a camera tracker
    : !app.status.sim ? "The simulator is not running, so there is no table to show."
    : "Waiting for the table…";
  hint.hidden = !hintText;
  hint.textContent = hintText;
  if (!drawQueued) { drawQueued = true; requestAnimationFrame(() => { drawQueued = false; draw(); }); }
}

window.addEventListener("resize", render);
renderPeers();
render();
connect();
