// Operator page: status and events over the WebSocket, teleop with stop-on-release,
// keyboard driving, and the emergency stop. The token comes from ?token=... once, then
// lives in sessionStorage (and leaves the address bar).
"use strict";

const TELEOP_PERIOD_MS = 100; // resend while held; the server's watchdog stops 300 ms after the last
const $ = (id) => document.getElementById(id);

function takeToken() {
  const url = new URL(window.location.href);
  const fromUrl = url.searchParams.get("token");
  if (fromUrl) {
    sessionStorage.setItem("hri-token", fromUrl);
    url.searchParams.delete("token");
    history.replaceState(null, "", url.pathname + url.search + url.hash);
  }
  return sessionStorage.getItem("hri-token");
}

let token = takeToken();
let socket = null;
let held = null; // direction currently held
let timer = null;

async function post(path, body) {
  const response = await fetch(path, {
    method: "POST",
    headers: { "Content-Type": "application/json", Authorization: `Bearer ${token}` },
    body: JSON.stringify(body),
  });
  if (response.status === 401) askToken();
  return response.json();
}

// POST with the token: the response's status and JSON body (null after a 401, which asks for the token).
async function postJson(path, body) {
  const response = await fetch(path, {
    method: "POST",
    headers: { "Content-Type": "application/json", Authorization: `Bearer ${token}` },
    body: JSON.stringify(body),
  });
  if (response.status === 401) { askToken(); return null; }
  return { ok: response.ok, status: response.status, body: await response.json().catch(() => ({})) };
}

// Save a response's body as a file the browser downloads.
async function saveAs(response, filename) {
  const url = URL.createObjectURL(await response.blob());
  const a = document.createElement("a");
  a.href = url;
  a.download = filename;
  a.click();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

function velocityFor(dir) {
  const v = parseFloat($("speed").value), w = parseFloat($("turn").value);
  return { forward: [v, 0], back: [-v, 0], left: [0, w], right: [0, -w], stop: [0, 0] }[dir];
}

async function sendTeleop(dir) {
  const [linear_mps, angular_radps] = velocityFor(dir);
  const applied = await post("/api/teleop", { linear_mps, angular_radps });
  if (applied && "linear_mps" in applied) {
    $("applied").textContent = `applied: ${applied.linear_mps.toFixed(2)} m/s, ${applied.angular_radps.toFixed(2)} rad/s`
      + (applied.clipped ? ` (clipped: ${applied.reason})` : "");
  }
}

function press(dir) {
  if (held === dir) return;
  release();
  held = dir;
  document.querySelector(`[data-dir="${dir}"]`)?.classList.add("active");
  sendTeleop(dir);
  if (dir !== "stop") timer = setInterval(() => sendTeleop(dir), TELEOP_PERIOD_MS);
}

function release() {
  if (held === null) return;
  document.querySelector(`[data-dir="${held}"]`)?.classList.remove("active");
  clearInterval(timer);
  timer = null;
  const wasMoving = held !== "stop";
  held = null;
  if (wasMoving) sendTeleop("stop");
}

for (const button of document.querySelectorAll(".pad button")) {
  const dir = button.dataset.dir;
  button.addEventListener("pointerdown", (e) => { e.preventDefault(); press(dir); });
  button.addEventListener("pointerup", release);
  button.addEventListener("pointerleave", release);
  button.addEventListener("pointercancel", release);
}
window.addEventListener("blur", release);

const KEYS = { w: "forward", arrowup: "forward", s: "back", arrowdown: "back",
               a: "left", arrowleft: "left", d: "right", arrowright: "right", " ": "stop" };
document.addEventListener("keydown", (e) => {
  if (e.target instanceof HTMLInputElement && e.target.type !== "range") return;  // typing a command
  if (e.key === "Escape") { post("/api/estop", { engaged: true }); return; }
  const dir = KEYS[e.key.toLowerCase()];
  if (dir) { e.preventDefault(); press(dir); }
});
document.addEventListener("keyup", (e) => {
  const dir = KEYS[e.key.toLowerCase()];
  if (dir && held === dir) release();
});

$("estop").addEventListener("click", () => post("/api/estop", { engaged: true }));
$("release").addEventListener("click", () => post("/api/estop", { engaged: false }));
$("speed").addEventListener("input", () => { $("speed-out").textContent = parseFloat($("speed").value).toFixed(2); });
$("turn").addEventListener("input", () => { $("turn-out").textContent = parseFloat($("turn").value).toFixed(1); });

$("command-form").addEventListener("submit", async (e) => {
  e.preventDefault();
  const text = $("command-text").value.trim();
  if (!text) return;
  $("command-reply").textContent = "…";
  const body = await post("/api/command", { text });
  showCommandResult(body, text, "text");
  $("command-text").value = "";
});

function showCommandResult(body, said, source) {
  if (!body || !("reply" in body)) { $("command-reply").textContent = "command failed"; return; }
  $("command-cfr").textContent = body.cfr || "(no frames)";
  $("command-reply").textContent = `robot: ${body.reply}`;
  if ($("speak").checked) speak(body.reply);
  const text = body.text || said;
  if (text && body.seq !== undefined) addExchange(body.seq, text, body.cfr || "", body.reply, source);
}

// The dialogue log: each exchange can be labelled with the frames it should have had. The
// console numbers them (seq); the status brings the latest, wherever they were said.
const shownExchanges = new Set();
function addExchange(seq, text, cfr, reply, source) {
  if (shownExchanges.has(seq)) return;
  shownExchanges.add(seq);
  const li = document.createElement("li");
  li.dataset.seq = String(seq);
  const line = (cls, content) => {
    const p = document.createElement("div");
    p.className = cls;
    p.textContent = content;
    li.append(p);
    return p;
  };
  const who = source === "text" ? "you" : `you (${source})`;
  const saidLine = line("said", `${who}: ${text}`);
  line("cfr", cfr || "(no frames)");
  line("reply", `robot: ${reply}`);
  const form = document.createElement("form");
  form.className = "label-form";
  form.hidden = true;
  const editor = document.createElement("textarea");
  editor.rows = 3;
  editor.value = cfr;
  editor.spellcheck = false;
  editor.setAttribute("aria-label", "frames as a CFR line");
  const button = (label, title = "", type = "button") => {
    const b = document.createElement("button");
    Object.assign(b, { type, textContent: label, title });
    return b;
  };
  const save = button("Save label", "", "submit");
  const act = button("Save and do", "Save the label, and have the robot act on these frames now");
  const cancel = button("Cancel");
  const sentence = document.createElement("input");
  sentence.className = "label-text";
  sentence.value = text;
  sentence.maxLength = 2000;
  sentence.setAttribute("aria-label", "the sentence (correct what was misheard)");
  form.append(sentence, editor, save, act, cancel);
  const bar = document.createElement("div");
  bar.className = "label-bar";
  const right = button("right", "The frames are right: keep this as a training example");
  const correct = button("correct", 'Write the frames it should have had, e.g. BRINGING(theme:"the mug",beneficiary:"me")');
  const state = document.createElement("span");
  state.className = "label-state";
  bar.append(right, correct, state);
  li.append(bar, form);
  const label = async (frames) => {
    state.textContent = "saving…";
    const response = await fetch("/api/annotations/commands", {
      method: "POST",
      headers: { "Content-Type": "application/json", Authorization: `Bearer ${token}` },
      body: JSON.stringify({ text: sentence.value.trim(), cfr: frames, source,
                             heard: sentence.value.trim() !== text ? text : null }),
    });
    if (response.status === 401) { askToken(); state.textContent = "not saved: the token is needed"; return false; }
    const body = await response.json().catch(() => ({}));
    if (response.status !== 201) {
      const detail = typeof body.detail === "string" ? body.detail : JSON.stringify(body.detail);
      state.textContent = `not saved: ${detail}`;
      state.classList.add("error");
      return false;
    }
    state.classList.remove("error");
    state.textContent = `saved as label #${body.id}${body.corrected ? " (corrected)" : ""}`;
    form.hidden = true;
    li.querySelector(".cfr").textContent = body.cfr || "(no frames)";
    li.querySelectorAll(".was").forEach((e) => e.remove());
    saidLine.textContent = `${who}: ${body.text}`;
    if (body.heard) {
      const misheard = document.createElement("div");
      misheard.className = "was";
      misheard.textContent = `heard: ${body.heard}`;
      saidLine.after(misheard);
    }
    if (body.corrected) {
      const was = document.createElement("div");
      was.className = "was";
      was.textContent = `parser: ${body.parsed_cfr || "(no frames)"}`;
      li.querySelector(".cfr").after(was);
    }
    return true;
    // the count comes with the next status (another tab may label too)
  };
  right.addEventListener("click", () => label(cfr));
  correct.addEventListener("click", () => { form.hidden = false; editor.focus(); });
  cancel.addEventListener("click", () => { form.hidden = true; });
  act.addEventListener("click", async () => {
    const frames = editor.value.trim();
    if (!(await label(frames))) return;
    $("command-reply").textContent = "…";
    const corrected = sentence.value.trim();
    showCommandResult(await post("/api/command", { text: corrected, cfr: frames }), corrected, source);
  });
  form.addEventListener("submit", (e) => { e.preventDefault(); label(editor.value.trim()); });
  const list = $("dialogue");
  const after = [...list.children].find((other) => Number(other.dataset.seq) < seq);
  list.insertBefore(li, after || null);  // newest first, whatever order they arrive in
  while (list.children.length > 30) list.lastChild.remove();
}

async function download(format) {
  const response = await fetch(`/api/annotations/commands/export?format=${format}`,
    { headers: { Authorization: `Bearer ${token}` } });
  if (response.status === 401) { askToken(); return; }
  if (!response.ok) { $("retrain-state").textContent = `export failed: HTTP ${response.status}`; return; }
  await saveAs(response, format === "jsonl" ? "command-labels.jsonl" : "command-labels-huric.zip");
}
$("retrain").addEventListener("click", async () => {
  const response = await fetch("/api/nlu/retrain", { method: "POST", headers: { Authorization: `Bearer ${token}` } });
  if (response.status === 401) { askToken(); return; }
  const body = await response.json().catch(() => ({}));
  if (response.status !== 202) $("retrain-state").textContent = `not retrained: ${body.detail}`;
  else showRetrain(body);
});

function showRetrain(r) {
  if (!r || r.state === "idle" || r.state === "unavailable") return;
  const text = {
    training: `retraining the parser with ${r.labels} labels…`,
    done: `retrained in ${r.seconds} s: it parses ${r.labels_fit_after} of ${r.labels} labels as labelled (before: ${r.labels_fit_before})`,
    failed: `retraining failed: ${r.detail}`,
  }[r.state];
  if (text) $("retrain-state").textContent = text;
  $("retrain").disabled = r.state === "training";
}
$("export-jsonl").addEventListener("click", (e) => { e.preventDefault(); download("jsonl"); });
$("export-huric").addEventListener("click", (e) => { e.preventDefault(); download("huric"); });

async function speak(text) {
  const response = await fetch("/api/tts", {
    method: "POST",
    headers: { "Content-Type": "application/json", Authorization: `Bearer ${token}` },
    body: JSON.stringify({ text }),
  });
  if (!response.ok) return;
  const url = URL.createObjectURL(await response.blob());
  const audio = new Audio(url);
  audio.onended = () => URL.revokeObjectURL(url);
  audio.play().catch(() => {});
}

// Push-to-talk: hold the microphone button; 16 kHz mono int16 chunks go over the socket.
let capture = null;

function toBase64(int16) {
  const bytes = new Uint8Array(int16.buffer);
  let binary = "";
  for (let i = 0; i < bytes.length; i += 0x8000) binary += String.fromCharCode(...bytes.subarray(i, i + 0x8000));
  return btoa(binary);
}

async function startTalking() {
  if (capture || !socket || socket.readyState !== WebSocket.OPEN) return;
  $("ptt").classList.add("active");
  try {
    const stream = await navigator.mediaDevices.getUserMedia({ audio: { channelCount: 1 } });
    const context = new AudioContext({ sampleRate: 16000 });
    const source = context.createMediaStreamSource(stream);
    const node = context.createScriptProcessor(4096, 1, 1);
    socket.send(JSON.stringify({ type: "audio_start", sample_rate_hz: context.sampleRate }));
    node.onaudioprocess = (e) => {
      if (capture === null || capture.node !== node) return;  // a buffer queued before the release
      const input = e.inputBuffer.getChannelData(0);
      const pcm = new Int16Array(input.length);
      for (let i = 0; i < input.length; i++) pcm[i] = Math.max(-1, Math.min(1, input[i])) * 0x7fff;
      socket.send(JSON.stringify({ type: "audio", pcm16_b64: toBase64(pcm) }));
    };
    source.connect(node);
    node.connect(context.destination);
    capture = { stream, context, node };
    $("command-reply").textContent = "listening…";
  } catch (err) {
    $("ptt").classList.remove("active");
    $("command-reply").textContent = `microphone unavailable: ${err.message}`;
  }
}

function stopTalking() {
  if (!capture) return;
  const { stream, context, node } = capture;
  capture = null;
  node.onaudioprocess = null;  // nothing may follow audio_end
  node.disconnect();
  stream.getTracks().forEach((t) => t.stop());
  context.close();
  $("ptt").classList.remove("active");
  $("command-reply").textContent = "recognising…";
  socket.send(JSON.stringify({ type: "audio_end" }));
}

$("ptt").addEventListener("pointerdown", (e) => { e.preventDefault(); startTalking(); });
$("ptt").addEventListener("pointerup", stopTalking);
$("ptt").addEventListener("pointerleave", stopTalking);

function showStatus(s) {
  $("backend").textContent = `${s.backend}`;
  $("fps").textContent = `${s.frames_per_s.toFixed(1)} fps`;
  $("latency").textContent = s.latency_ms === null ? "latency –" : `latency ${s.latency_ms.toFixed(0)} ms`;
  $("pose").textContent = s.pose ? `x ${s.pose.x_m.toFixed(2)}  y ${s.pose.y_m.toFixed(2)}  θ ${s.pose.yaw_rad.toFixed(2)}` : "";
  $("room").textContent = s.room ? `room: ${s.room}` : "";
  // the devices the robot can switch: "lamp on · kitchen light off"
  $("devices").textContent = (s.devices || []).map((d) => `${d.name} ${d.on ? "on" : "off"}`).join(" · ");
  // what the robot knows the objects from: the truth, or only what its semantic map has seen
  const knows = s.dialogue && s.dialogue.knowledge;
  $("knowledge").textContent = knows ? `objects: ${knows === "map" ? "semantic map" : "ground truth"}` : "";
  if (s.dialogue && typeof s.dialogue.annotations === "number") $("label-count").textContent = String(s.dialogue.annotations);
  const lm = s.dialogue && s.dialogue.asr_lm;
  $("asr-lm").textContent = lm ? ` (the recogniser expects ${lm.label_sentences} labelled sentence${lm.label_sentences === 1 ? "" : "s"})` : "";
  if (s.dialogue) showRetrain(s.dialogue.retrain);
  showScenario(s.scenario);
  showRoomLabels(s.room_labels);
  for (const e of (s.dialogue && s.dialogue.log) || []) {
    if (e.seq !== undefined) addExchange(e.seq, e.text, e.cfr, e.reply, e.source);
  }
  $("estop").classList.toggle("engaged", s.estop);
  $("estop").textContent = s.estop ? "E-STOP ENGAGED" : "EMERGENCY STOP";
  $("release").hidden = !s.estop;
  const link = $("link");
  link.textContent = s.connected ? "robot connected" : "robot DISCONNECTED";
  link.className = `pill ${s.connected ? "up" : "down"}`;
}

// Room labels: the camera's frames kept as the room named, from Label to Stop (room_labels in the status).
$("room-start").addEventListener("click", async () => {
  const r = await postJson("/api/annotations/rooms", { room: $("room-name").value });
  if (!r) return;
  if (!r.ok) { $("room-state").textContent = `not labelling: ${r.body.detail || r.status}`; return; }
  showRoomLabels(r.body);
});
$("room-stop").addEventListener("click", () => post("/api/annotations/rooms", { room: null }));
$("export-rooms").addEventListener("click", async (e) => {
  e.preventDefault();
  const response = await fetch("/api/annotations/rooms/export", { headers: { Authorization: `Bearer ${token}` } });
  if (response.status === 401) { askToken(); return; }
  if (!response.ok) {
    const body = await response.json().catch(() => ({}));
    $("room-state").textContent = `not exported: ${body.detail || response.status}`;
    return;
  }
  await saveAs(response, "room-labels.zip");
});

function showRoomLabels(r) {
  if (!r) return;
  $("room-count").textContent = String(r.count);
  const labelling = r.labelling !== null && r.labelling !== undefined;
  $("room-start").hidden = labelling;
  $("room-stop").hidden = !labelling;
  $("room-name").disabled = labelling;
  const rooms = Object.entries(r.by_room || {}).map(([room, n]) => `${room} ${n}`).join(", ");
  if (labelling) $("room-state").textContent = `labelling as ${r.labelling}: ${r.frames} frame${r.frames === 1 ? "" : "s"}`;
  else if (r.error) $("room-state").textContent = `stopped: ${r.error}`;
  else $("room-state").textContent = rooms ? `labelled: ${rooms}` : "";
}

// The use case: started here, followed through the status (scenario), its table fetched when a
// request has been scored.
let scenarioShown = -1;
let scenarioName = "granny";
$("scenario-name").addEventListener("change", () => {
  $("scenario-spoken-label").hidden = $("scenario-name").value !== "granny";  // visitors are not spoken to
});
$("scenario-start").addEventListener("click", async () => {
  scenarioName = $("scenario-name").value;
  const r = await postJson(`/api/scenarios/${scenarioName}`, { spoken: $("scenario-spoken").checked });
  if (!r) return;
  if (!r.ok) { $("scenario-state").textContent = `not started: ${r.body.detail || r.status}`; return; }
  scenarioShown = -1;
  showScenario({ ...r.body, done: 0, of: null });
});
$("scenario-cancel").addEventListener("click", () => post(`/api/scenarios/${scenarioName}/cancel`, {}));

function showScenario(sc) {
  if (!sc || sc.state === "idle") return;
  if (sc.name && sc.name !== scenarioName) { scenarioName = sc.name; scenarioShown = -1; }
  const running = sc.state === "running";
  $("scenario-start").disabled = running;
  $("scenario-cancel").hidden = !running;
  const of = sc.of ? ` of ${sc.of}` : "";
  const what = scenarioName === "welcoming" ? "visitors" : "requests";
  const score = `${sc.achievements} of ${sc.max_achievements} achievements, ${sc.penalties} penalt${sc.penalties === 1 ? "y" : "ies"}`;
  $("scenario-state").textContent = {
    running: `running: ${sc.done}${of} ${what} scored; ${score}`,
    done: `done: ${score}`,
    cancelled: `cancelled after ${sc.done} ${what}: ${score}`,
    failed: `failed: ${sc.error}`,
  }[sc.state] || sc.state;
  if (sc.done !== scenarioShown) { scenarioShown = sc.done; showScenarioTasks(); }
}

async function showScenarioTasks() {
  const response = await fetch(`/api/scenarios/${scenarioName}`, { headers: { Authorization: `Bearer ${token}` } });
  if (!response.ok) return;
  const report = await response.json();
  const list = $("scenario-tasks");
  list.replaceChildren();
  for (const t of report.tasks || []) {
    const li = document.createElement("li");
    const said = document.createElement("span");
    said.className = "said";
    said.textContent = t.say !== undefined ? `“${t.say}”` : `the ${t.role}`;
    const score = document.createElement("span");
    score.className = t.penalties.length ? "score lost" : "score";
    score.textContent = ` ${t.achievements.length}/${t.max_achievements}`;
    const detail = document.createElement("div");
    detail.className = "hint";
    const heard = t.say !== undefined && t.heard !== t.say ? `heard “${t.heard}”; ` : "";
    const greeted = t.role !== undefined ? `greeted as ${t.greeted_as || "nobody"}; ` : "";
    detail.textContent = heard + greeted
      + (t.achievements.join(", ") || "nothing achieved")
      + (t.penalties.length ? `; penalties: ${t.penalties.join(", ")}` : "")
      + (t.note ? ` (${t.note})` : "");
    li.append(said, score, detail);
    list.append(li);
  }
}

function addEvents(events) {
  const list = $("events");
  for (const ev of events) {
    const li = document.createElement("li");
    li.className = ev.kind;
    li.textContent = `${new Date(ev.stamp_s * 1000).toLocaleTimeString()} ${ev.text}`;
    list.prepend(li);
  }
  while (list.children.length > 200) list.lastChild.remove();
}

function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  socket = new WebSocket(`${scheme}://${location.host}/api/events`, [`bearer.${token}`]);
  socket.onmessage = (msg) => {
    const data = JSON.parse(msg.data);
    if (data.type === "status") { showStatus(data.status); addEvents(data.events); }
    else if (data.type === "command") {
      showCommandResult(data, data.heard, "voice");
      if (data.heard !== undefined) $("command-text").placeholder = `heard: ${data.heard || "(nothing)"}`;
    } else if (data.type === "error") { $("command-reply").textContent = `error: ${JSON.stringify(data.detail)}`; }
  };
  socket.onclose = () => {
    $("link").textContent = "console link down, reconnecting…";
    $("link").className = "pill down";
    setTimeout(connect, 1000);
  };
}

function askToken() {
  $("auth").hidden = false;
}

$("auth-form").addEventListener("submit", (e) => {
  e.preventDefault();
  token = $("auth-token").value.trim();
  sessionStorage.setItem("hri-token", token);
  $("auth").hidden = true;
  if (socket) socket.close(); else connect();
});

async function start() {
  const config = await (await fetch("/api/ui-config")).json();
  if (config.viser_port) {
    $("view").src = `${location.protocol}//${location.hostname}:${config.viser_port}/`;
  }
  for (const room of config.rooms || []) {  // suggestions for room labels: the floor plan's areas
    const option = document.createElement("option");
    option.value = room;
    $("room-names").append(option);
  }
  if (config.limits) {
    $("speed").max = config.limits.max_linear_mps;
    $("turn").max = config.limits.max_angular_radps;
  }
  if (!token) askToken(); else connect();
}

start();
