// The teaching page: plain JavaScript over the JSON API of teachable.web.app (no build step,
// nothing downloaded). Sheet coordinates are centimetres with y up; the SVG draws y down, so
// every point goes through toSvg / fromEvent.
"use strict";

(() => {
  const SVGNS = "http://www.w3.org/2000/svg";
  const START_RADIUS = 0.8;   // cm: a stroke that begins this close to the start is a demonstration
  const SNAP_RADIUS = 0.7;    // cm: a stroke that ends this close to a goal demonstrates that goal
  const PATH_GRAB = 0.5;      // cm: pressing this close to the predicted path starts a refinement
  const GOAL_PICK = 0.45;     // cm: a click this close to a goal selects it
  const CLICK_SLOP = 0.3;     // cm: a press that moves farther than this is a stroke, not a click
  const GOAL_RADIUS = 0.22;   // cm: a goal's disc
  const RING_RADIUS = 0.5;    // cm: the ring round the goal the robot asks for
  const REFINE_WIDTH = 8;     // phase steps: width of the bump a drag applies to the path
  const MAX_SAMPLES = 5000;   // the API's limit
  const HEATMAP_N = 50;

  const $ = (id) => document.getElementById(id);
  const svg = $("sheet");
  const view = {
    state: null, heat: null, prediction: null, selection: null,
    strategy: "max-uncertainty", newItems: new Set(), version: 0, greeted: false,
    explored: new Map(),   // exploration item id -> what its execution aimed at (this session)
    lastExplore: null,     // the message of the latest Explore
  };

  // ---------------------------------------------------------------- small helpers
  const dist = (a, b) => Math.hypot(a[0] - b[0], a[1] - b[1]);
  const round = (v, digits) => Number(v.toFixed(digits));
  const fmt = (v) => v.toFixed(3);
  const pointText = (p) => `(${p[0].toFixed(2)}, ${p[1].toFixed(2)})`;
  const toSvg = (p) => [p[0], 10 - p[1]];
  const pointsAttr = (path) => path.map((p) => toSvg(p).join(",")).join(" ");

  function el(name, attrs = {}, parent = null) {
    const node = document.createElementNS(SVGNS, name);
    for (const [key, value] of Object.entries(attrs)) node.setAttribute(key, value);
    if (parent) parent.appendChild(node);
    return node;
  }

  function fromEvent(event) {
    const point = svg.createSVGPoint();
    point.x = event.clientX;
    point.y = event.clientY;
    const q = point.matrixTransform(svg.getScreenCTM().inverse());
    return [q.x, 10 - q.y];
  }

  // Client (CSS pixel) coordinates of a sheet point: used by scripts and the browser test.
  function toClient(x, y) {
    const point = svg.createSVGPoint();
    point.x = x;
    point.y = 10 - y;
    const q = point.matrixTransform(svg.getScreenCTM());
    return { x: q.x, y: q.y };
  }

  function status(message, isError = false) {
    const node = $("status");
    node.textContent = message;
    node.classList.toggle("error", isError);
  }

  async function api(method, url, body) {
    // X-Teachable: the server refuses a request that changes something without it (or a
    // same-origin Origin header); a cross-site form cannot send it.
    const options = { method, headers: { "X-Teachable": "1" } };
    if (body !== undefined) {
      options.headers["Content-Type"] = "application/json";
      options.body = JSON.stringify(body);
    }
    const response = await fetch(url, options);
    let data = null;
    try { data = await response.json(); } catch (_) { data = null; }
    if (!response.ok) {
      throw new Error((data && data.message) || `${response.status} ${response.statusText}`);
    }
    return data;
  }

  // ---------------------------------------------------------------- colours
  const BLUE = [33, 102, 172], LIGHT = [247, 247, 247], RED = [178, 24, 43];
  const mix = (a, b, s) => a.map((v, i) => Math.round(v + (b[i] - v) * s));
  const clamp = (v) => Math.min(1, Math.max(0, v));

  // Diverging on a log scale around the threshold: blue (certain) -> light at unc_max -> red.
  function colour(v, low, threshold, high) {
    if (v < threshold) {
      return mix(BLUE, LIGHT, clamp(Math.log(v / low) / Math.log(threshold / low)));
    }
    return mix(LIGHT, RED, clamp(Math.log(v / threshold) / Math.log(high / threshold)));
  }

  function goalColour(v, heat) {
    const s = v < heat.unc_max
      ? clamp(Math.log(v / heat.low) / Math.log(heat.unc_max / heat.low))
      : clamp(Math.log(v / heat.unc_max) / Math.log(heat.high / heat.unc_max));
    const c = v < heat.unc_max ? mix(BLUE, [146, 197, 222], s) : mix([244, 165, 130], RED, s);
    return `rgb(${c.join(",")})`;
  }

  // ---------------------------------------------------------------- location hash
  function readHash() {
    const params = new URLSearchParams(location.hash.slice(1));
    if (params.has("strategy")) view.strategy = params.get("strategy");
    if (params.has("goal")) {
      view.selection = { kind: "goal", index: Number(params.get("goal")) };
    } else if (params.has("at")) {
      const at = params.get("at").split(",").map(Number);
      if (at.length === 2 && at.every(Number.isFinite)) view.selection = { kind: "point", context: at };
    }
  }

  function writeHash() {
    const params = new URLSearchParams();
    params.set("strategy", view.strategy);
    if (view.selection && view.selection.kind === "goal") params.set("goal", view.selection.index);
    if (view.selection && view.selection.kind === "point") params.set("at", view.selection.context.join(","));
    history.replaceState(null, "", `#${params.toString()}`);
  }

  function selectionContext() {
    const s = view.selection;
    if (!s) return null;
    if (s.kind === "point") return s.context;
    const goal = view.state && view.state.goals[s.index];
    return goal ? goal.context : null;
  }

  // ---------------------------------------------------------------- loading
  async function load() {
    const [state, heat] = await Promise.all([
      api("GET", `/api/state?strategy=${encodeURIComponent(view.strategy)}`),
      api("GET", `/api/heatmap?n=${HEATMAP_N}`),
    ]);
    view.state = state;
    view.heat = heat;
    if (view.selection && view.selection.kind === "goal" && !state.goals[view.selection.index]) {
      view.selection = null;
    }
    const context = selectionContext();
    view.prediction = context
      ? await api("GET", `/api/predict?x=${context[0]}&y=${context[1]}`) : null;
    render();
    view.version += 1;
    document.body.dataset.events = String(state.n_events);
    document.body.dataset.items = String(state.items.length);
    document.body.dataset.version = String(view.version);
    document.body.dataset.ready = "1";
  }

  let queue = Promise.resolve();
  function refresh() {
    queue = queue.then(load).catch((error) => status(error.message, true));
    return queue;
  }

  async function act(label, work) {
    document.body.dataset.busy = "1";
    try {
      const message = await work();
      if (message) status(message);
    } catch (error) {
      status(`${label}: ${error.message}`, true);
    } finally {
      await refresh();
      delete document.body.dataset.busy;
    }
  }

  // ---------------------------------------------------------------- rendering
  function render() {
    const { state, heat } = view;
    $("store-name").textContent = state.store;
    $("strategy").value = view.strategy;
    $("undo").disabled = state.undoable === null;
    $("undo").title = state.undoable === null ? "nothing to undo"
      : `undo item ${state.undoable}`;
    $("redo").disabled = state.redoable === null;
    $("redo").title = state.redoable === null ? "nothing undone since the last new item"
      : `record item ${state.redoable} again`;
    renderHeatmap(heat);
    renderLegend(heat);
    renderStatic(state);
    renderItems(state);
    renderPrediction();
    renderGoals(state, heat);
    placeLabels(state);
    renderTable(state);
    renderHistory(state);
    renderRequest(state);
    renderExploreLog(state);
    if (!view.greeted) {
      status("Ready: draw from the black square to a goal.");
      view.greeted = true;
    }
  }

  function renderHeatmap(heat) {
    const n = heat.x.length;
    const canvas = document.createElement("canvas");
    canvas.width = n;
    canvas.height = n;
    const context = canvas.getContext("2d");
    const image = context.createImageData(n, n);
    for (let row = 0; row < n; row++) {
      const values = heat.uncertainty[n - 1 - row];  // the first canvas row is the top (high y)
      for (let col = 0; col < n; col++) {
        const c = colour(values[col], heat.low, heat.unc_max, heat.high);
        const k = 4 * (row * n + col);
        image.data.set([c[0], c[1], c[2], 150], k);
      }
    }
    context.putImageData(image, 0, 0);
    $("heatmap").setAttribute("href", canvas.toDataURL("image/png"));
  }

  function renderLegend(heat) {
    const canvas = $("legend-bar");
    const context = canvas.getContext("2d");
    const span = Math.log(heat.high / heat.low);
    for (let i = 0; i < canvas.width; i++) {
      const v = heat.low * Math.exp((span * i) / (canvas.width - 1));
      context.fillStyle = `rgb(${colour(v, heat.low, heat.unc_max, heat.high).join(",")})`;
      context.fillRect(i, 0, 1, canvas.height);
    }
    $("legend-low").textContent = fmt(heat.low);
    $("legend-high").textContent = fmt(heat.high);
    const threshold = $("legend-threshold");
    threshold.textContent = `unc_max = ${heat.unc_max}`;
    threshold.style.left = `${(100 * Math.log(heat.unc_max / heat.low)) / span}%`;
    threshold.style.transform = "translateX(-50%)";
  }

  function renderStatic(state) {
    const ws = state.workspace;
    const region = $("goal-region");
    region.setAttribute("x", ws.goal_low[0]);
    region.setAttribute("y", 10 - ws.goal_high[1]);
    region.setAttribute("width", ws.goal_high[0] - ws.goal_low[0]);
    region.setAttribute("height", ws.goal_high[1] - ws.goal_low[1]);
    const [sx, sy] = toSvg(ws.start);
    $("start").setAttribute("x", sx - 0.18);
    $("start").setAttribute("y", sy - 0.18);
    const axes = $("axes");
    if (!axes.childElementCount) {
      for (let v = 0; v <= 10; v += 2) {
        el("line", { class: "tick", x1: v, y1: 10, x2: v, y2: 10.12 }, axes);
        el("text", { class: "axis-label", x: v - 0.08, y: 10.45 }, axes).textContent = v;
        el("line", { class: "tick", x1: -0.12, y1: 10 - v, x2: 0, y2: 10 - v }, axes);
        el("text", { class: "axis-label", x: -0.55, y: 10 - v + 0.1 }, axes).textContent = v;
      }
    }
  }

  function renderItems(state) {
    const group = $("items");
    group.replaceChildren();
    const aims = $("aims");
    aims.replaceChildren();
    for (const item of state.items) {
      const aim = view.explored.get(item.id);
      if (aim) {   // a self-explored sample: from where its execution ended to the goal it aimed at
        const [x1, y1] = toSvg(item.context), [x2, y2] = toSvg(aim.goal);
        el("line", { class: "aim", x1, y1, x2, y2, "data-id": item.id }, aims);
      }
      const cls = `${item.source}${view.newItems.has(item.id) ? " new" : ""}`;
      el("polyline", {
        class: `item ${cls}`, points: pointsAttr(item.path), "data-id": item.id,
        "data-source": item.source,
      }, group);
      const [x, y] = toSvg(item.context);
      el("circle", { class: `item-end ${item.source}`, cx: x, cy: y, r: 0.09 }, group);
    }
  }

  function renderPrediction() {
    const band = $("band");
    const mean = $("mean-path");
    const marker = $("selection-marker");
    band.replaceChildren();
    marker.replaceChildren();
    $("preview-path").setAttribute("points", "");
    const p = view.prediction;
    if (!p) {
      mean.setAttribute("points", "");
      mean.removeAttribute("data-uncertainty");
      $("selected-text").textContent = "Nothing selected: click a goal or a point.";
      $("verdict").textContent = "";
      $("verdict").className = "verdict";
      return;
    }
    band.setAttribute("class", `band ${p.verdict}`);
    p.mean.forEach((point, t) => {
      const [x, y] = toSvg(point);
      el("circle", { cx: x, cy: y, r: Math.min(2 * p.std[t][0], 6) }, band);  // a 2-sigma disc
    });
    mean.setAttribute("points", pointsAttr(p.mean));
    mean.setAttribute("class", `mean-path ${p.verdict}`);
    mean.dataset.uncertainty = String(p.uncertainty);
    if (view.selection.kind === "point") {
      const [x, y] = toSvg(p.context);
      el("circle", { class: "selection-point", cx: x, cy: y, r: 0.18 }, marker);
    }
    const what = p.goal_index !== null ? `goal ${p.goal_index} ${pointText(p.context)}`
      : `point ${pointText(p.context)}`;
    const data = p.item_id !== null ? `; its data is item ${p.item_id}` : "; no data here yet";
    $("selected-text").textContent = `${what}: unc = ${fmt(p.uncertainty)}${data}. `
      + "The band is ±2 standard deviations per step; drag the path to refine it.";
    const verdict = $("verdict");
    verdict.className = `verdict ${p.verdict}`;
    verdict.dataset.verdict = p.verdict;
    verdict.textContent = p.verdict === "execute"
      ? `Execute the predicted path (unc = ${fmt(p.uncertainty)} < unc_max = ${p.unc_max})`
      : p.uncertainty < p.unc_max   // below the trigger, yet the gate refuses: it says why
        ? `Ask for a demonstration first: ${p.message}`
        : `Ask for a demonstration first (unc = ${fmt(p.uncertainty)} ≥ unc_max = ${p.unc_max})`;
  }

  function renderGoals(state, heat) {
    const group = $("goals");
    group.replaceChildren();
    const labels = $("goal-labels");
    labels.replaceChildren();
    const selected = view.selection && view.selection.kind === "goal" ? view.selection.index : -1;
    for (const goal of state.goals) {
      const [x, y] = toSvg(goal.context);
      const g = el("g", {
        class: `goal ${goal.certain ? "certain" : "uncertain"}${goal.index === selected ? " selected" : ""}`,
        "data-index": goal.index, "data-uncertainty": goal.uncertainty,
        "data-certain": goal.certain, "data-has-data": goal.has_data,
      }, group);
      el("circle", { cx: x, cy: y, r: GOAL_RADIUS, fill: goalColour(goal.uncertainty, heat) }, g);
      const label = el("g", { class: "label", "data-index": goal.index }, labels);
      el("text", { x: 0, y: 0 }, label).textContent = goal.index;
      el("text", { class: "value", x: 0, y: 0.3 }, label).textContent = fmt(goal.uncertainty);
    }
    const marker = $("request-marker");
    marker.replaceChildren();
    if (state.next_request !== null) {
      const goal = state.goals[state.next_request];
      const [x, y] = toSvg(goal.context);
      const g = el("g", { class: "next-request", "data-goal": goal.index }, marker);
      el("circle", { cx: x, cy: y, r: RING_RADIUS }, g);
      el("text", { x: 0, y: 0 }, g).textContent = "?";
    }
  }

  // ---------------------------------------------------------------- label layout
  // Greedy placement in SVG units: the "?" first, then each goal's number and value, at the
  // first of a few spots round its disc (round the ring, for the requested goal) whose box
  // meets no goal disc, no ring and no label placed before, and stays on the drawing.
  const boxOf = (cx, cy, r) => ({ x0: cx - r, y0: cy - r, x1: cx + r, y1: cy + r });
  const meets = (a, b) => a.x0 < b.x1 && b.x0 < a.x1 && a.y0 < b.y1 && b.y0 < a.y1;
  const overlap = (a, b) => Math.max(0, Math.min(a.x1, b.x1) - Math.max(a.x0, b.x0))
    * Math.max(0, Math.min(a.y1, b.y1) - Math.max(a.y0, b.y0));

  function spots(cx, cy, radius, w, h) {
    const out = [];
    for (const r of [radius + 0.04, radius + 0.35]) {
      const d = r * Math.SQRT1_2;
      out.push([cx + r, cy - h / 2], [cx - r - w, cy - h / 2], [cx - w / 2, cy - r - h],
        [cx - w / 2, cy + r], [cx + d, cy - d - h], [cx + d, cy + d], [cx - d - w, cy - d - h],
        [cx - d - w, cy + d]);
    }
    return out;
  }

  function place(node, cx, cy, radius, obstacles) {
    node.removeAttribute("transform");
    const b = node.getBBox();
    const bounds = { x0: -0.6, y0: -0.6, x1: 10.6, y1: 10.6 };   // the SVG's viewBox
    let best = null, bestCost = Infinity;
    for (const [x0, y0] of spots(cx, cy, radius, b.width, b.height)) {
      const box = { x0, y0, x1: x0 + b.width, y1: y0 + b.height };
      const outside = box.x0 < bounds.x0 || box.y0 < bounds.y0 || box.x1 > bounds.x1
        || box.y1 > bounds.y1;
      const cost = obstacles.reduce((sum, o) => sum + overlap(box, o), 0) + (outside ? 100 : 0);
      if (cost < bestCost) { best = box; bestCost = cost; }
      if (cost === 0) break;
    }
    node.setAttribute("transform", `translate(${best.x0 - b.x} ${best.y0 - b.y})`);
    obstacles.push(best);
  }

  function placeLabels(state) {
    const centres = new Map(state.goals.map((g) => [g.index, toSvg(g.context)]));
    const obstacles = [...centres.values()].map(([x, y]) => boxOf(x, y, GOAL_RADIUS + 0.02));
    const ring = $("request-marker").querySelector(".next-request");
    const requested = ring ? Number(ring.dataset.goal) : null;
    if (ring) {
      const [x, y] = centres.get(requested);
      obstacles.push(boxOf(x, y, RING_RADIUS + 0.04));
      place(ring.querySelector("text"), x, y, RING_RADIUS, obstacles);
    }
    for (const label of $("goal-labels").children) {
      const index = Number(label.dataset.index);
      const [x, y] = centres.get(index);
      place(label, x, y, index === requested ? RING_RADIUS + 0.04 : GOAL_RADIUS, obstacles);
    }
  }

  function renderTable(state) {
    const body = $("goal-table").tBodies[0];
    body.replaceChildren();
    const selected = view.selection && view.selection.kind === "goal" ? view.selection.index : -1;
    for (const goal of state.goals) {
      const row = document.createElement("tr");
      row.dataset.index = goal.index;
      row.dataset.uncertainty = goal.uncertainty;
      row.className = [goal.certain ? "certain" : "uncertain",
        goal.index === selected ? "selected" : "",
        goal.index === state.next_request ? "next" : ""].join(" ").trim();
      const cells = [goal.index, pointText(goal.context), fmt(goal.uncertainty),
        goal.certain ? "execute" : "ask", goal.has_data ? `item ${goal.item_id}` : "—"];
      cells.forEach((text, i) => {
        const cell = row.insertCell();
        cell.textContent = text;
        if (i === 2) cell.className = "unc";
      });
      const remove = document.createElement("button");
      remove.className = "remove";
      remove.type = "button";
      remove.title = `remove goal ${goal.index} from the page (its data stays in the store)`;
      remove.textContent = "×";
      remove.addEventListener("click", (event) => {
        event.stopPropagation();
        removeGoal(goal.index);
      });
      row.insertCell().appendChild(remove);
      row.addEventListener("click", () => select({ kind: "goal", index: goal.index }));
      body.appendChild(row);
    }
    const certain = state.goals.filter((g) => g.certain).length;
    $("summary").textContent = `${certain} of ${state.goals.length} goals certain · `
      + `${state.items.length} items in the skill · ${state.n_events} events in the store · `
      + `mean unc ${fmt(state.mean_uncertainty)}`;
  }

  function renderHistory(state) {
    const list = $("history");
    list.replaceChildren();
    for (const event of [...state.history].reverse()) {
      const li = document.createElement("li");
      li.value = event.id;
      li.dataset.kind = event.kind;
      li.textContent = `${event.text} · ${event.created.slice(11, 19)} UTC`;
      list.appendChild(li);
    }
  }

  function renderRequest(state) {
    const text = $("request-text");
    const j = state.next_request;
    text.dataset.goal = j === null ? "" : String(j);
    if (j !== null) {
      const goal = state.goals[j];
      text.textContent = `The robot asks for a demonstration at goal ${j} ${pointText(goal.context)} `
        + `(unc = ${fmt(goal.uncertainty)}), marked “?” on the sheet.`;
    } else if (state.all_certain) {
      text.textContent = `Every goal is certain (unc < ${state.unc_max}): no request.`;
    } else {
      text.textContent = "Every uncertain goal already has data: no request.";
    }
    if (state.untrusted_fit && state.untrusted_fit.length) {
      text.textContent += ` The model's last fit is not trusted (${state.untrusted_fit.join("; ")}):`
        + " no goal is certain until a fit ends inside its bounds.";
    }
  }

  // The log lists the self-explored items that are in the skill now (an undone one leaves it),
  // with what their execution aimed at where this page ran it.
  function renderExploreLog(state) {
    const log = $("explore-log");
    log.replaceChildren();
    for (const item of state.items.filter((i) => i.source === "exploration")) {
      const li = document.createElement("li");
      li.dataset.id = item.id;
      const aim = view.explored.get(item.id);
      li.textContent = aim
        ? `item ${item.id}: executed goal ${aim.goal_index} (unc ${fmt(aim.uncertainty_before)}), `
          + `ended at ${pointText(item.context)}, ${dist(item.context, aim.goal).toFixed(2)} cm from it; `
          + `learned there, goal ${aim.goal_index}'s unc → ${fmt(aim.uncertainty_after)}`
        : `item ${item.id}: a self-explored sample, learned where it ended, ${pointText(item.context)}`;
      log.appendChild(li);
    }
    const message = $("explore-message");
    message.textContent = view.lastExplore || "";
    log.scrollTop = log.scrollHeight;
  }

  function exploreMessage(r) {
    const n = r.added.length;
    let text = n === 0 ? "Self-exploration executed nothing"
      : `Self-exploration ran ${n} of the ${r.steps_requested} `
        + `step${r.steps_requested === 1 ? "" : "s"}`;
    if (n === 1) {
      const [a] = r.added;
      text += `: it executed goal ${a.goal_index} and learned the path where it really ended, `
        + `${pointText(a.reached)}, ${dist(a.reached, a.goal).toFixed(2)} cm from goal ${a.goal_index}.`;
    } else if (n > 1) {
      text += `: it executed goals ${r.added.map((a) => a.goal_index).join(", ")} and learned each `
        + "path where it really ended, "
        + `${r.added.map((a) => dist(a.reached, a.goal).toFixed(2)).join(", ")} cm from its goal.`;
    } else {
      text += ".";
    }
    const refused = r.refused || [];
    if (refused.length) {
      text += ` The gate refused goal${refused.length === 1 ? "" : "s"} `
        + `${refused.map((g) => g.goal_index).join(", ")} (the predicted path leaves the sheet) `
        + `and skipped ${refused.length === 1 ? "it" : "them"}: demonstrate there.`;
    }
    if (r.stopped) text += ` It stopped because ${r.stopped}.`;
    return text;
  }

  // ---------------------------------------------------------------- actions
  function select(selection) {
    view.selection = selection;
    writeHash();
    refresh();
  }

  function nearestGoal(point, radius) {
    let best = null, bestDistance = radius;
    for (const goal of view.state.goals) {
      const d = dist(point, goal.context);
      if (d <= bestDistance) { best = goal.index; bestDistance = d; }
    }
    return best;
  }

  function nearestStep(path, point) {
    let best = 0, bestDistance = Infinity;
    path.forEach((p, t) => {
      const d = dist(p, point);
      if (d < bestDistance) { best = t; bestDistance = d; }
    });
    return { step: best, distance: bestDistance };
  }

  // Move the path by `delta` around step k with a Gaussian bump in phase that is zero at both
  // ends, so that the start and the goal stay where they are.
  function deform(path, k, delta) {
    const last = path.length - 1;
    const w = path.map((_, t) => Math.exp(-((t - k) ** 2) / (2 * REFINE_WIDTH ** 2)));
    const w0 = w[0], w1 = w[last];
    const pinned = w.map((v, t) => Math.max(0, v - (w0 * (1 - t / last) + w1 * (t / last))));
    const scale = pinned[k] > 0.2 ? 1 / pinned[k] : 1;
    return path.map((p, t) => [p[0] + delta[0] * pinned[t] * scale, p[1] + delta[1] * pinned[t] * scale]);
  }

  function thin(points, times) {
    if (points.length <= MAX_SAMPLES) return [points, times];
    const keep = [];
    for (let i = 0; i < MAX_SAMPLES; i++) keep.push(Math.round((i * (points.length - 1)) / (MAX_SAMPLES - 1)));
    return [keep.map((i) => points[i]), keep.map((i) => times[i])];
  }

  async function submitDrawing(points, stamps) {
    const length = points.slice(1).reduce((sum, p, i) => sum + dist(p, points[i]), 0);
    if (points.length < 5 || length < 1) {
      status("That stroke was too short: draw from the black square all the way to a goal.", true);
      return;
    }
    const end = points[points.length - 1];
    const goal = nearestGoal(end, SNAP_RADIUS);
    const context = goal !== null ? view.state.goals[goal].context : [round(end[0], 2), round(end[1], 2)];
    let times = stamps.map((t) => round((t - stamps[0]) / 1000, 6));
    [points, times] = thin(points, times);
    const increasing = times.every((t, i) => i === 0 || t > times[i - 1]);
    const body = { context, trajectory: points.map((p) => [round(p[0], 4), round(p[1], 4)]) };
    if (increasing) body.times = times;
    await act("Demonstration", async () => {
      const r = await api("POST", "/api/demonstrations", body);
      view.newItems = new Set([r.id]);
      view.selection = r.goal_index !== null ? { kind: "goal", index: r.goal_index }
        : { kind: "point", context };
      writeHash();
      const where = r.goal_index !== null ? `goal ${r.goal_index}` : `point ${pointText(context)}`;
      return `Recorded demonstration (item ${r.id}) for ${where}: unc ${fmt(r.uncertainty_before)} → `
        + `${fmt(r.uncertainty_after)}.`;
    });
  }

  async function submitRefinement(path) {
    const context = selectionContext();
    await act("Refinement", async () => {
      const body = { context, trajectory: path.map((p) => [round(p[0], 4), round(p[1], 4)]) };
      const r = await api("POST", "/api/refinements", body);
      view.newItems = new Set([r.id]);
      return r.replaces !== null
        ? `Refined: item ${r.id} replaces item ${r.replaces}; unc ${fmt(r.uncertainty_after)}.`
        : `No data here yet: the corrected path was recorded as demonstration item ${r.id}.`;
    });
  }

  async function addGoal(point) {
    await act("Add goal", async () => {
      const r = await api("POST", "/api/goals", { context: [round(point[0], 2), round(point[1], 2)] });
      view.selection = { kind: "goal", index: r.goals.length - 1 };
      writeHash();
      return `Added goal ${r.goals.length - 1} ${pointText(point)}.`;
    });
  }

  async function removeGoal(index) {
    await act("Remove goal", async () => {
      await api("DELETE", `/api/goals/${index}`);
      const s = view.selection;
      if (s && s.kind === "goal") {
        if (s.index === index) view.selection = null;
        else if (s.index > index) s.index -= 1;
      }
      writeHash();
      return `Removed goal ${index} from the page (its data stays in the store).`;
    });
  }

  // ---------------------------------------------------------------- pointer input
  // Pointer events cover mouse, pen and touch alike (touch-action: none on the sheet).
  let gesture = null;

  svg.addEventListener("pointerdown", (event) => {
    if (event.button > 0 || !view.state || document.body.dataset.busy) return;
    const point = fromEvent(event);
    if ($("add-goal-mode").checked) {
      addGoal(point);
      return;
    }
    if (dist(point, view.state.workspace.start) <= START_RADIUS) {
      gesture = { kind: "draw", points: [point], times: [event.timeStamp] };
      $("stroke").setAttribute("points", pointsAttr(gesture.points));
    } else if (view.prediction && nearestStep(view.prediction.mean, point).distance <= PATH_GRAB) {
      const { step } = nearestStep(view.prediction.mean, point);
      gesture = { kind: "refine", step, origin: point, path: view.prediction.mean, moved: null };
    } else {   // a click (select) unless it moves: then a stroke that missed the start
      gesture = { kind: "press", origin: point, points: [point], stray: false };
    }
    svg.setPointerCapture(event.pointerId);
    event.preventDefault();
  });

  svg.addEventListener("pointermove", (event) => {
    if (!gesture) return;
    if (gesture.kind === "draw") {
      const events = event.getCoalescedEvents ? event.getCoalescedEvents() : [];
      for (const e of events.length ? events : [event]) {
        const point = fromEvent(e);
        const last = gesture.points[gesture.points.length - 1];
        if (e.timeStamp <= gesture.times[gesture.times.length - 1] || dist(point, last) < 1e-4) continue;
        gesture.points.push(point);
        gesture.times.push(e.timeStamp);
      }
      $("stroke").setAttribute("points", pointsAttr(gesture.points));
    } else if (gesture.kind === "press") {
      const point = fromEvent(event);
      gesture.points.push(point);
      if (!gesture.stray && dist(point, gesture.origin) > CLICK_SLOP) {
        gesture.stray = true;
        status(strayMessage(gesture.origin), true);
        $("start").classList.add("flash");
      }
      if (gesture.stray) {
        $("stroke").setAttribute("points", pointsAttr(gesture.points));
        $("stroke").classList.add("stray");
      }
    } else {
      const point = fromEvent(event);
      const delta = [point[0] - gesture.origin[0], point[1] - gesture.origin[1]];
      gesture.moved = deform(gesture.path, gesture.step, delta);
      $("preview-path").setAttribute("points", pointsAttr(gesture.moved));
    }
    event.preventDefault();
  });

  function strayMessage(origin) {
    const away = dist(origin, view.state.workspace.start);
    return `Not recorded: that stroke began ${away.toFixed(1)} cm from the start (the black `
      + `square); a demonstration must begin within ${START_RADIUS} cm of it. Draw again from the square.`;
  }

  function endGesture(event, cancelled) {
    if (!gesture) return;
    const done = gesture;
    gesture = null;
    if (svg.hasPointerCapture(event.pointerId)) svg.releasePointerCapture(event.pointerId);
    $("stroke").setAttribute("points", "");
    $("stroke").classList.remove("stray");
    if (cancelled) {
      $("preview-path").setAttribute("points", "");
      return;
    }
    if (done.kind === "press") {
      if (done.stray) {
        status(strayMessage(done.origin), true);
        setTimeout(() => $("start").classList.remove("flash"), 1600);
        return;
      }
      const goal = nearestGoal(done.origin, GOAL_PICK);
      select(goal !== null ? { kind: "goal", index: goal }
        : { kind: "point", context: [round(done.origin[0], 2), round(done.origin[1], 2)] });
    } else if (done.kind === "draw") {
      submitDrawing(done.points, done.times);
    } else if (done.moved && dist(fromEvent(event), done.origin) >= 0.05) {
      submitRefinement(done.moved);
    } else {
      $("preview-path").setAttribute("points", "");
    }
  }

  svg.addEventListener("pointerup", (event) => endGesture(event, false));
  svg.addEventListener("pointercancel", (event) => endGesture(event, true));

  // ---------------------------------------------------------------- buttons
  $("strategy").addEventListener("change", (event) => {
    view.strategy = event.target.value;
    writeHash();
    refresh();
  });

  $("explore").addEventListener("click", () => {
    const steps = Number($("explore-steps").value);
    act("Explore", async () => {
      const r = await api("POST", "/api/explore", { steps, strategy: view.strategy });
      for (const a of r.added) view.explored.set(a.id, a);
      view.newItems = new Set(r.added.map((a) => a.id));
      view.lastExplore = exploreMessage(r);
      return view.lastExplore;
    });
  });

  $("undo").addEventListener("click", () => act("Undo", async () => {
    const r = await api("POST", "/api/undo");
    view.newItems = new Set(r.restored !== null ? [r.restored] : []);
    view.lastExplore = null;
    return `Undid item ${r.undone} (${r.source})`
      + (r.restored !== null ? `; item ${r.restored} is back.` : ".") + " The history keeps both.";
  }));

  $("redo").addEventListener("click", () => act("Redo", async () => {
    const r = await api("POST", "/api/redo");
    view.newItems = new Set([r.id]);
    if (view.explored.has(r.redone)) view.explored.set(r.id, view.explored.get(r.redone));
    return `Redid item ${r.redone} (${r.source}) as item ${r.id}`
      + (r.replaces !== null ? `, replacing item ${r.replaces}.` : ".");
  }));

  window.addEventListener("hashchange", () => { readHash(); refresh(); });

  window.teachable = { toClient, refresh, view };
  readHash();
  refresh();
})();
