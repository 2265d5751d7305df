// The trial page: draws the world's grid from the embedded JSON, animates the demonstration,
// counts plays and times the answer. No other script runs on the study's pages.
"use strict";

(function () {
  const SVG = "http://www.w3.org/2000/svg";
  const CELL = 60;

  function el(name, attrs, parent) {
    const node = document.createElementNS(SVG, name);
    for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, String(v));
    if (parent) parent.appendChild(node);
    return node;
  }

  function store(key, value) {
    try {
      if (value === undefined) return window.sessionStorage.getItem(key);
      window.sessionStorage.setItem(key, String(value));
    } catch (e) { /* storage unavailable: counts restart on reload */ }
    return null;
  }

  function setup() {
    for (const sw of document.querySelectorAll(".swatch[data-color]")) sw.style.background = sw.dataset.color;
    for (const range of document.querySelectorAll("input[type=range]")) {
      const out = range.parentElement.querySelector("output");
      range.addEventListener("input", () => { if (out) out.textContent = range.value; });
    }
    const dataNode = document.getElementById("trial-data");
    if (!dataNode) return;
    const data = JSON.parse(dataNode.textContent);
    const world = data.world;
    const svg = document.getElementById("grid");
    const W = world.width, H = world.height;
    svg.setAttribute("viewBox", `0 0 ${W * CELL} ${H * CELL}`);
    svg.setAttribute("width", W * CELL);
    svg.setAttribute("height", H * CELL);
    const px = (x) => x * CELL, py = (y) => (H - 1 - y) * CELL;  // (0, 0) is the lower-left cell
    const free = new Map(world.cells.map((c) => [`${c.x},${c.y}`, c]));
    const tiles = el("g", { class: "tiles" }, svg);
    for (let y = 0; y < H; y++) {
      for (let x = 0; x < W; x++) {
        const c = free.get(`${x},${y}`);
        if (!c) {
          el("rect", { x: px(x), y: py(y), width: CELL, height: CELL, class: "wall" }, tiles);
          continue;
        }
        el("rect", { x: px(x), y: py(y), width: CELL, height: CELL, fill: c.color, class: "tile",
                     "data-feature": c.feature }, tiles);
        if (c.absorbing) {
          el("rect", { x: px(x) + 5, y: py(y) + 5, width: CELL - 10, height: CELL - 10, class: "absorbing" }, tiles);
        }
        if (c.label) {
          const t = el("text", { x: px(x) + CELL / 2, y: py(y) + CELL / 2 + 6, class: "label" }, tiles);
          t.textContent = c.label;
        }
      }
    }
    const [sx, sy] = world.start;
    el("circle", { cx: px(sx) + CELL / 2, cy: py(sy) + CELL / 2, r: CELL * 0.38, class: "start" }, svg);
    const st = el("text", { x: px(sx) + 6, y: py(sy) + 16, class: "start-label" }, svg);
    st.textContent = "start";
    const trail = el("polyline", { points: "", class: "trail" }, svg);
    const path = data.path;
    const agent = el("circle", { cx: px(path[0][0]) + CELL / 2, cy: py(path[0][1]) + CELL / 2, r: CELL * 0.22,
                                 class: "agent", id: "agent" }, svg);

    const play = document.getElementById("play");
    const status = document.getElementById("status");
    const playsField = document.getElementById("plays");
    const timeField = document.getElementById("time_ms");
    const submit = document.getElementById("submit");
    const form = document.getElementById("answer-form");
    const key = "pedirl:" + data.key;
    let plays = parseInt(store(key + ":plays") || "0", 10) || 0;
    let first = parseInt(store(key + ":shown") || "0", 10);
    if (!first) { first = Date.now(); store(key + ":shown", first); }
    let timer = null;

    function show(step) {
      const pts = path.slice(0, step + 1).map(([x, y]) => `${px(x) + CELL / 2},${py(y) + CELL / 2}`);
      trail.setAttribute("points", pts.join(" "));
      agent.setAttribute("cx", px(path[step][0]) + CELL / 2);
      agent.setAttribute("cy", py(path[step][1]) + CELL / 2);
    }

    function refresh() {
      playsField.value = String(plays);
      const ready = !data.require_play || plays > 0;
      submit.disabled = !ready;
      play.textContent = plays > 0 ? "Replay" : "Play";
      if (plays > 0) status.textContent = `Played ${plays} time${plays === 1 ? "" : "s"}.`;
      document.body.dataset.plays = String(plays);
    }

    play.addEventListener("click", () => {
      if (timer !== null) return;
      play.disabled = true;
      status.textContent = "Playing...";
      let step = 0;
      show(0);
      timer = window.setInterval(() => {
        step += 1;
        if (step < path.length) { show(step); status.textContent = `Step ${step} of ${path.length - 1}`; return; }
        window.clearInterval(timer);
        timer = null;
        plays += 1;
        store(key + ":plays", plays);
        play.disabled = false;
        refresh();
      }, data.step_ms);
    });

    form.addEventListener("submit", (event) => {
      if (submit.disabled) { event.preventDefault(); return; }
      timeField.value = String(Math.max(0, Date.now() - first));
      submit.disabled = true;  // one post per answer; the server refuses a second one anyway
    });

    if (plays > 0) show(path.length - 1); else show(0);
    refresh();
  }

  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", setup);
  else setup();
})();
