// catchmap report: legends, the workspace's group selector, the throw table (sort,
// filter) and the replays. No network: everything the page needs is in it or beside it.
(function () {
  "use strict";
  const data = JSON.parse(document.getElementById("report-data").textContent);

  document.querySelectorAll(".legend button").forEach(function (button) {
    button.addEventListener("click", function () {
      const figure = button.closest("figure");
      button.classList.toggle("off");
      figure.querySelectorAll('svg [data-series="' + button.dataset.series + '"]')
        .forEach(function (mark) { mark.classList.toggle("hidden"); });
    });
  });

  const pick = document.getElementById("workspace-group");
  if (pick) {
    pick.addEventListener("change", function () {
      document.querySelectorAll(".workspace").forEach(function (block) {
        block.classList.toggle("hidden", block.dataset.group !== pick.value);
      });
    });
  }

  const columns = [
    ["group", "group", "text"], ["name", "throw", "text"], ["outcome", "outcome", "text"],
    ["reason", "reason / kind", "text"], ["error_mm", "error [mm]", 1],
    ["rel_mps", "rel. speed [m/s]", 2], ["contact_mps", "contact [m/s]", 2],
    ["tau", "peak τ/τmax", 2], ["qd", "peak q̇/q̇max", 2], ["margin_rad", "margin [rad]", 3],
    ["cost", "cost E", 3], ["t_catch_ms", "catch [ms]", 0],
  ];
  const table = document.getElementById("throws");
  const state = { key: null, up: true, outcome: "", reason: "", text: "" };

  function select(label, values, key) {
    const wrap = document.createElement("label");
    wrap.textContent = label + " ";
    const box = document.createElement("select");
    box.id = "filter-" + key;
    ["", ...values].forEach(function (v) {
      const option = document.createElement("option");
      option.value = v;
      option.textContent = v || "all";
      box.appendChild(option);
    });
    box.addEventListener("change", function () { state[key] = box.value; render(); });
    wrap.appendChild(box);
    return wrap;
  }

  function unique(key) {
    return Array.from(new Set(data.throws.map(function (r) { return r[key]; }))).sort();
  }

  function cell(row, column) {
    const value = row[column[0]];
    if (value === null || value === undefined) return "–";
    return column[2] === "text" ? String(value) : Number(value).toFixed(column[2]);
  }

  function render() {
    let rows = data.throws.filter(function (r) {
      return (!state.outcome || r.outcome === state.outcome) &&
        (!state.reason || r.reason === state.reason) &&
        (!state.text || r.name.indexOf(state.text) >= 0);
    });
    if (state.key) {
      const key = state.key, sign = state.up ? 1 : -1;
      rows = rows.slice().sort(function (a, b) {
        const x = a[key], y = b[key];
        if (x === y) return 0;
        if (x === null) return 1;
        if (y === null) return -1;
        return (x < y ? -1 : 1) * sign;
      });
    }
    // Built as nodes, text as textContent: no name from the JSON is ever parsed as HTML.
    const head = document.createElement("thead"), top = head.insertRow();
    columns.forEach(function (c) {
      const th = document.createElement("th");
      th.dataset.key = c[0];
      if (c[0] === state.key) th.className = "sorted" + (state.up ? " up" : "");
      th.textContent = c[1];
      th.addEventListener("click", function () {
        state.up = state.key === c[0] ? !state.up : true;
        state.key = c[0];
        render();
      });
      top.appendChild(th);
    });
    const body = document.createElement("tbody");
    rows.forEach(function (r) {
      const tr = body.insertRow();
      tr.className = r.outcome;
      columns.forEach(function (c) {
        const td = tr.insertCell();
        if (c[2] === "text") td.className = "text";
        td.textContent = cell(r, c);
      });
    });
    table.replaceChildren(head, body);
    table.dataset.rows = String(rows.length);
  }

  const filters = document.getElementById("filters");
  filters.appendChild(select("outcome", unique("outcome"), "outcome"));
  filters.appendChild(select("reason", unique("reason"), "reason"));
  const search = document.createElement("input");
  search.placeholder = "throw name contains";
  search.addEventListener("input", function () { state.text = search.value; render(); });
  filters.appendChild(search);
  render();

  document.querySelectorAll("section.replay[data-replay]").forEach(function (section) {
    const replay = data.replays[Number(section.dataset.replay)];
    const cursor = JSON.parse(section.dataset.cursor);
    const img = section.querySelector("img.frame");
    const scrub = section.querySelector(".scrub");
    const button = section.querySelector(".play");
    const time = section.querySelector(".time"), phase = section.querySelector(".phase");
    let timer = null, preloaded = false;

    function show(k) {
      scrub.value = String(k);
      img.src = replay.frames[k];
      time.textContent = "t = " + replay.t_ms[k].toFixed(0) + " ms";
      phase.textContent = replay.phase[k];
      section.querySelectorAll("line.cursor").forEach(function (line) {
        line.setAttribute("x1", cursor[k]);
        line.setAttribute("x2", cursor[k]);
      });
      section.dataset.frame = String(k);
    }
    function stop() { clearInterval(timer); timer = null; button.textContent = "play"; }
    button.addEventListener("click", function () {
      if (timer) { stop(); return; }
      if (!preloaded) {
        replay.frames.forEach(function (src) { new Image().src = src; });
        preloaded = true;
      }
      let k = Number(scrub.value);
      if (k >= replay.frames.length - 1) k = 0;
      button.textContent = "pause";
      timer = setInterval(function () {
        if (k >= replay.frames.length - 1) { stop(); return; }
        show(++k);
      }, 40);
    });
    scrub.addEventListener("input", function () { stop(); show(Number(scrub.value)); });
    show(0);
  });
  document.body.dataset.ready = "1";
})();
