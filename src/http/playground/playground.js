// pulso playground: a form over the public API. No framework, no build step.
// Query parameters: expr, ts, method (fill the form), input, amp, param, phase, ic (the
// response's input kind, amplitude, rate or frequency, phase in degrees, initial outputs
// y[-1], y[-2], ... of G(z)), run=0 (do not run on load),
// only=step|response|bode|nyquist|pzmap (show that plot alone, 800x500, for screenshots).
"use strict";

(function () {
  const $ = (id) => document.getElementById(id);
  const PLOTS = ["step", "response", "bode", "pzmap", "nyquist"];
  const INPUT_FIELDS = ["input", "amp", "param", "phase", "ic"];
  const params = new URLSearchParams(window.location.search);
  const only = PLOTS.includes(params.get("only")) ? params.get("only") : null;

  // ---- the API ----

  class Problem extends Error {
    constructor(path, status, body) {
      const detail = body && body.detail ? body.detail : "HTTP " + status;
      super(detail);
      this.path = path;
      this.status = status;
      this.body = body || { detail: detail, status: status, title: "Error" };
    }
  }

  async function post(path, body) {
    let r;
    try {
      r = await fetch(path, {
        method: "POST",
        headers: { "Content-Type": "application/json" },
        body: JSON.stringify(body),
      });
    } catch (e) {
      throw new Problem(path, 0, { title: "Network error", detail: String(e), status: 0 });
    }
    const ct = r.headers.get("Content-Type") || "";
    if (!r.ok) {
      let p = null;
      if (ct.includes("json")) {
        try { p = await r.json(); } catch (_) { p = null; }
      }
      throw new Problem(path, r.status, p);
    }
    return ct.startsWith("image/svg+xml") ? r.text() : r.json();
  }

  // ---- formatting ----

  function num(v) {
    if (v === null || v === undefined) return null;
    if (!isFinite(v)) return String(v);
    if (v === 0) return "0";
    const a = Math.abs(v);
    if (a >= 1e6 || a < 1e-4) return v.toExponential(3).replace(/\.?0+e/, "e");
    return String(Number(v.toPrecision(4)));
  }

  function complex(c) {
    const re = num(c.re);
    if (!c.im) return re;
    const im = num(Math.abs(c.im));
    return re + (c.im < 0 ? " − " : " + ") + im + "j";
  }

  function roots(list) {
    if (!list || list.length === 0) return "none";
    return list.map(complex).join(", ");
  }

  function text(el, s) {
    el.textContent = s;
  }

  // ---- errors next to their input ----

  const ERROR_BOXES = ["expr-error", "ts-error", "method-error", "form-error",
    ...INPUT_FIELDS.map((k) => k + "-error")];

  function clearErrors() {
    for (const id of ERROR_BOXES) {
      const b = $(id);
      b.hidden = true;
      b.textContent = "";
    }
    for (const id of ["expr", "ts", "method", ...INPUT_FIELDS]) $(id).removeAttribute("aria-invalid");
  }

  // where a problem's field pointer belongs in the form
  function boxFor(field) {
    if (!field) return ["form-error", null];
    if (field.startsWith("/system/expr") || field === "/system") return ["expr-error", "expr"];
    if (field.startsWith("/system/ts")) return ["expr-error", "expr"];
    if (field.startsWith("/system")) return ["expr-error", "expr"];
    if (field === "/ts") return ["ts-error", "ts"];
    if (field === "/method" || field === "/prewarp_frequency") return ["method-error", "method"];
    if (field === "/input/amplitude") return ["amp-error", "amp"];
    if (field === "/input/rate" || field === "/input/frequency") return ["param-error", "param"];
    if (field === "/input/phase") return ["phase-error", "phase"];
    if (field.startsWith("/input")) return ["input-error", "input"];
    if (field.startsWith("/initial")) return ["ic-error", "ic"];
    return ["form-error", null];
  }

  function showProblem(p) {
    const body = p.body || {};
    const [boxId, inputId] = boxFor(body.field);
    const box = $(boxId);
    box.textContent = "";
    const head = document.createElement("p");
    head.className = "problem-title";
    const strong = document.createElement("strong");
    strong.textContent = (body.title || "Error") + (body.status ? " (" + body.status + ")" : "");
    head.appendChild(strong);
    head.appendChild(document.createTextNode(" " + (body.detail || p.message)));
    box.appendChild(head);
    const meta = document.createElement("p");
    meta.className = "problem-meta";
    const parts = [];
    if (body.code) parts.push("code " + body.code);
    if (body.field) parts.push("field " + body.field);
    // the parser's column is the last "at column N" of the detail
    const cols = [...(body.detail || "").matchAll(/at column (\d+)/g)];
    const column = cols.length ? parseInt(cols[cols.length - 1][1], 10) : null;
    if (column !== null) parts.push("column " + column);
    meta.textContent = parts.join(" · ");
    box.appendChild(meta);
    if (column !== null && inputId === "expr") {
      // the expression with a caret under the column
      const src = $("expr").value;
      const pre = document.createElement("pre");
      pre.className = "caret";
      pre.textContent = src + "\n" + " ".repeat(Math.max(0, column - 1)) + "^";
      box.appendChild(pre);
      const input = $("expr");
      input.focus();
      const at = Math.min(src.length, Math.max(0, column - 1));
      try { input.setSelectionRange(at, Math.min(src.length, at + 1)); } catch (_) { /* not focusable */ }
    }
    if (inputId) $(inputId).setAttribute("aria-invalid", "true");
    box.hidden = false;
  }

  // ---- the tables ----

  function fillTable(id, rows) {
    const tbody = $(id).querySelector("tbody");
    tbody.textContent = "";
    for (const [label, a, b] of rows) {
      const tr = document.createElement("tr");
      const th = document.createElement("th");
      th.scope = "row";
      th.textContent = label;
      tr.appendChild(th);
      for (const v of [a, b]) {
        const td = document.createElement("td");
        td.textContent = v;
        tr.appendChild(td);
      }
      tbody.appendChild(tr);
    }
  }

  // The peak is shown only when it is a real extremum: reached before the horizon's last
  // sample, with |y| lower again at the end (the plot's rule, src/plot/step.rs real_peak).
  // A response still rising at the end of the horizon has no peak: "—".
  const PEAK_SLACK = 1e-6;
  function realPeak(r) {
    const pk = r.info.peak, tp = r.info.peak_time;
    if (pk === null || pk === undefined || tp === null || tp === undefined || !r.t.length) return false;
    const tEnd = r.t[r.t.length - 1], yEnd = r.y[r.y.length - 1];
    return tp < tEnd && Math.abs(yEnd) < pk * (1 - PEAK_SLACK);
  }

  function stepRows(c, d) {
    const f = (r, k, unit, none) => {
      if (r instanceof Problem) return "error: " + r.message;
      if (!r) return "…";
      if (!r.stable) return "unstable";
      if ((k === "peak" || k === "peak_time") && !realPeak(r)) return "—";
      const v = num(r.info[k]);
      return v === null ? none : v + unit;
    };
    return [
      ["rise time", f(c, "rise_time", " s", "—"), f(d, "rise_time", " s", "—")],
      ["settling time (2 %)", f(c, "settling_time", " s", "—"), f(d, "settling_time", " s", "—")],
      ["overshoot", f(c, "overshoot", " %", "—"), f(d, "overshoot", " %", "—")],
      ["peak", f(c, "peak", "", "—"), f(d, "peak", "", "—")],
      ["peak time", f(c, "peak_time", " s", "—"), f(d, "peak_time", " s", "—")],
      ["steady state", f(c, "steady_state", "", "—"), f(d, "steady_state", "", "—")],
    ];
  }

  function marginRows(c, d) {
    const f = (r, k, unit) => {
      if (r instanceof Problem) return "error: " + r.message;
      if (!r) return "…";
      const v = num(r[k]);
      return v === null ? "∞" : v + unit;
    };
    const st = (r) => (r instanceof Problem || !r ? "—" : r.stable ? "stable" : "unstable");
    const dms = (r) => {
      if (r instanceof Problem || !r) return "—";
      const v = num(r.delay_margin_samples);
      return v === null ? (r.delay_margin === null ? "∞" : "—") : v;
    };
    return [
      ["gain margin", f(c, "gain_margin_db", " dB"), f(d, "gain_margin_db", " dB")],
      ["phase crossover", f(c, "phase_crossover_frequency", " rad/s"), f(d, "phase_crossover_frequency", " rad/s")],
      ["phase margin", f(c, "phase_margin", "°"), f(d, "phase_margin", "°")],
      ["gain crossover", f(c, "gain_crossover_frequency", " rad/s"), f(d, "gain_crossover_frequency", " rad/s")],
      ["delay margin", f(c, "delay_margin", " s"), f(d, "delay_margin", " s")],
      ["delay margin (samples)", "—", dms(d)],
      ["closed loop", st(c), st(d)],
    ];
  }

  function steadyRows(c, d) {
    const bad = (r) => r instanceof Problem ? "error: " + r.message : !r ? "…" : null;
    // an error constant: null is infinite
    const k = (r, key) => bad(r) || (num(r[key]) === null ? "∞" : num(r[key]));
    // a limit of the loop: null is infinite when the loop is stable, else it does not exist
    const lim = (r, get) => {
      const b = bad(r);
      if (b) return b;
      if (!r.stable) return "— (unstable)";
      const v = num(get(r));
      return v === null ? "∞" : v;
    };
    const type = (r) => bad(r) || String(r.type);
    const st = (r) => bad(r) || (r.stable ? "stable" : "unstable");
    return [
      ["type", type(c), type(d)],
      ["Kp", k(c, "kp"), k(d, "kp")],
      ["Kv", k(c, "kv"), k(d, "kv")],
      ["Ka", k(c, "ka"), k(d, "ka")],
      ["error to a step", lim(c, (r) => r.errors.step), lim(d, (r) => r.errors.step)],
      ["error to a ramp", lim(c, (r) => r.errors.ramp), lim(d, (r) => r.errors.ramp)],
      ["error to a parabola", lim(c, (r) => r.errors.parabola), lim(d, (r) => r.errors.parabola)],
      ["y∞ for a step disturbance", lim(c, (r) => r.disturbance.step), lim(d, (r) => r.disturbance.step)],
      ["closed loop", st(c), st(d)],
    ];
  }

  // ---- plots ----

  function showPlot(kind, svgOrProblem) {
    const fig = $("fig-" + kind);
    const holder = fig.querySelector(".svg");
    holder.textContent = "";
    if (svgOrProblem instanceof Problem) {
      const p = document.createElement("p");
      p.className = "problem plot-problem";
      const b = svgOrProblem.body || {};
      p.textContent = "The " + kind + " plot failed: " + (b.detail || svgOrProblem.message) +
        (b.field ? " (field " + b.field + ")" : "");
      holder.appendChild(p);
      fig.dataset.state = "error";
      return;
    }
    // the service's own SVG (text is escaped there; no scripts): inline, so CSS and
    // screen readers see its classes, title and description
    holder.innerHTML = svgOrProblem;
    fig.dataset.state = "done";
  }

  // ---- the run ----

  let generation = 0;

  function readForm() {
    return {
      expr: $("expr").value.trim(),
      tsText: $("ts").value.trim(),
      method: $("method").value,
      input: $("input").value,
      amp: $("amp").value.trim(),
      param: $("param").value.trim(),
      phase: $("phase").value.trim(),
      ic: $("ic").value.trim(),
    };
  }

  // a number as typed: the service answers for one that is not (naming its field)
  function number(text) {
    const v = Number(text);
    return text !== "" && isFinite(v) ? v : text;
  }

  // the simulate input and initial conditions of the form
  function inputOf(f) {
    const input = { kind: f.input };
    if (f.amp !== "") input.amplitude = number(f.amp);
    if (f.input === "exponential") input.rate = number(f.param);
    if (f.input === "sine") {
      input.frequency = number(f.param);
      if (f.phase !== "") input.phase = number(f.phase);
    }
    return input;
  }

  function initialOf(f) {
    if (f.ic === "") return null;
    return { output: f.ic.split(/[\s,;]+/).filter((x) => x !== "").map(number) };
  }

  // the parameter fields the chosen input takes
  function syncInputFields() {
    const kind = $("input").value;
    const param = kind === "exponential" || kind === "sine";
    $("param").disabled = !param;
    $("phase").disabled = kind !== "sine";
    text($("param-label"), kind === "sine" ? "ω (rad/s)" : "a (1/s)");
  }

  function syncUrl(f) {
    const q = new URLSearchParams();
    q.set("expr", f.expr);
    q.set("ts", f.tsText);
    q.set("method", f.method);
    q.set("input", f.input);
    q.set("amp", f.amp);
    if (f.input === "exponential" || f.input === "sine") q.set("param", f.param);
    if (f.input === "sine") q.set("phase", f.phase);
    if (f.ic !== "") q.set("ic", f.ic);
    if (only) q.set("only", only);
    history.replaceState(null, "", "?" + q.toString());
  }

  // Everything that needs only the form starts at once (the continuous step, margins and
  // analysis, the step, Bode and Nyquist plots, which discretise themselves); what needs
  // G(z) starts when /v1/c2d answers. Each part is shown as soon as it arrives.
  async function run() {
    const gen = ++generation;
    clearErrors();
    const f = readForm();
    syncUrl(f);
    document.body.dataset.state = "running";
    delete document.body.dataset.completeMs;
    text($("status"), "Asking the service…");
    // the sample time goes to the service as typed: it answers for a bad one
    const tsNum = Number(f.tsText);
    const ts = f.tsText !== "" && isFinite(tsNum) ? tsNum : f.tsText;
    const cont = { expr: f.expr };
    const current = () => gen === generation;
    const settle = (p) => p.then((v) => v, (e) => (e instanceof Problem ? e : new Problem("?", 0, { detail: String(e) })));

    // the page's skeleton right away: placeholders where answers will go
    text($("display"), "…");
    text($("method-name"), "");
    for (const id of ["poles", "zeros", "delay"]) text($(id), "…");
    text($("display-c"), f.expr);
    $("warnings").textContent = "";
    let sc = null, sd = null, mc = null, md = null, ssc = null, ssd = null;
    const tables = () => {
      fillTable("step-info", stepRows(sc, sd));
      fillTable("margins", marginRows(mc, md));
      fillTable("steady-state", steadyRows(ssc, ssd));
    };
    tables();
    for (const k of PLOTS) {
      $("fig-" + k).querySelector(".svg").textContent = "";
      $("fig-" + k).dataset.state = "running";
    }
    $("result").hidden = false;

    const c2d = settle(post("/v1/c2d", { system: cont, ts: ts, method: f.method }));
    const size = only ? { width: 800, height: 500 } : {};
    const overlay = { c2d: { ts: ts, method: f.method }, ...size };
    const wanted = only ? [only] : PLOTS;
    const plot = (k, body) =>
      settle(post("/v1/plot/" + k, body)).then((v) => {
        if (!current()) return;
        showPlot(k, v);
        // a problem with the chosen input or initial conditions: next to its field too
        const field = v instanceof Problem && v.body ? v.body.field || "" : "";
        if (field.startsWith("/input") || field.startsWith("/initial")) showProblem(v);
      });
    const plotBodies = {
      step: { system: cont, plot: { ...overlay, title: "Step response" } },
      bode: { system: cont, plot: { ...overlay, title: "Bode diagram" } },
      nyquist: { system: cont, plot: { ...overlay, title: "Nyquist diagram" } },
    };
    const parts = wanted.filter((k) => k !== "pzmap" && k !== "response").map((k) => plot(k, plotBodies[k]));
    parts.push(settle(post("/v1/steady_state", { plant: cont })).then((r) => { if (current()) { ssc = r; tables(); } }));
    const stepC = settle(post("/v1/step", { system: cont }));
    parts.push(stepC.then((r) => { if (current()) { sc = r; tables(); } }));
    parts.push(settle(post("/v1/margins", { system: cont })).then((r) => { if (current()) { mc = r; tables(); } }));
    settle(post("/v1/analyze", { system: cont })).then((a) => {
      if (current() && !(a instanceof Problem)) text($("display-c"), a.system.display);
    });

    const d = await c2d;
    if (!current()) return;
    if (d instanceof Problem) {
      showProblem(d);
      $("result").hidden = true;
      document.body.dataset.state = "error";
      text($("status"), "The service rejected the input: " + (d.body.detail || d.message));
      return;
    }
    const sys = d.system;
    text($("display"), sys.display);
    text($("method-name"), "(" + d.method + ", T = " + num(sys.ts) + " s)");
    text($("poles"), roots(sys.poles));
    text($("zeros"), roots(sys.zeros));
    text($("delay"), sys.delay ? sys.delay + " sample" + (sys.delay === 1 ? "" : "s") + " (z^-" + sys.delay + ")" : "none");
    for (const w of d.warnings || []) {
      const li = document.createElement("li");
      li.textContent = w.message;
      $("warnings").appendChild(li);
    }
    if (wanted.includes("pzmap")) {
      parts.push(plot("pzmap", { system: sys, plot: { ...size, title: "Pole-zero map of G(z)" } }));
    }
    parts.push(settle(post("/v1/margins", { system: sys })).then((r) => { if (current()) { md = r; tables(); } }));
    parts.push(settle(post("/v1/steady_state", { plant: sys })).then((r) => { if (current()) { ssd = r; tables(); } }));
    // the response of G(z) on the same horizon as the step table and plot
    const horizon = stepC.then((c) => (!(c instanceof Problem) && c.t.length ? c.t[c.t.length - 1] : null));
    if (wanted.includes("response")) {
      parts.push(horizon.then((tf) => {
        const body = { system: sys, input: inputOf(f), plot: { ...size, title: "Response of G(z)" } };
        const init = initialOf(f);
        if (init) body.initial = init;
        if (tf !== null) body.t_final = tf;
        return plot("response", body);
      }));
    }
    // one horizon for the table and the plot: G(z) on G(s)'s horizon, as the step plot
    // draws its c2d overlay
    parts.push(horizon.then((tf) => {
      const body = { system: sys };
      if (tf !== null) body.t_final = tf;
      return settle(post("/v1/step", body));
    }).then((r) => { if (current()) { sd = r; tables(); } }));

    await Promise.all(parts);
    if (!current()) return;
    const ms = Math.round(performance.now());
    document.body.dataset.completeMs = String(ms);
    document.body.dataset.state = "done";
    text($("status"), "Done: " + sys.display);
  }

  // ---- start ----

  function start() {
    if (params.has("expr")) $("expr").value = params.get("expr");
    if (params.has("ts")) $("ts").value = params.get("ts");
    if (params.has("method")) {
      const m = params.get("method");
      const sel = $("method");
      if (![...sel.options].some((o) => o.value === m)) {
        const o = document.createElement("option");
        o.value = m;
        o.textContent = m;
        sel.appendChild(o);
      }
      sel.value = m;
    }
    for (const k of ["amp", "param", "phase", "ic"]) {
      if (params.has(k)) $(k).value = params.get(k);
    }
    if (params.has("input")) {
      const sel = $("input");
      const kind = params.get("input");
      if (![...sel.options].some((o) => o.value === kind)) {
        const o = document.createElement("option");
        o.value = kind;
        o.textContent = kind;
        sel.appendChild(o);
      }
      sel.value = kind;
    }
    syncInputFields();
    $("input").addEventListener("change", syncInputFields);
    if (only) {
      document.body.classList.add("only", "only-" + only);
    }
    $("form").addEventListener("submit", (ev) => {
      ev.preventDefault();
      run();
    });
    if (params.get("run") !== "0") run();
  }

  if (document.readyState === "loading") {
    document.addEventListener("DOMContentLoaded", start);
  } else {
    start();
  }
})();
