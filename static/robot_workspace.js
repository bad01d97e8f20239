// ACT-FLEX monitor, the robots page: what a dry run derived, drawn. The tool-down workspace as
// a side view (radius against height, the robot's base frame) and, per product, the placements
// the dry run picked it at. Uses app.js's el; robots.js calls workspaceFigure and servedTable.
"use strict";

const SVG_NS = "http://www.w3.org/2000/svg";
const SIDE = { width: 360, height: 240, pad: 34 }; // px of the drawing and of its margin

/** Build an SVG element as app.js's el builds an HTML one (text is never parsed). */
function svgEl(tag, attrs = {}, ...children) {
  const node = document.createElementNS(SVG_NS, tag);
  for (const [key, value] of Object.entries(attrs)) node.setAttribute(key, String(value));
  for (const child of children.flat()) {
    if (child !== null && child !== undefined) node.append(child instanceof Node ? child : String(child));
  }
  return node;
}

/** Metres to the drawing's pixels: r to the right, z up, both at one scale. */
function sideScale(ws) {
  const dep = ws.deposit || { r: 0, z: 0 };
  const rMax = Math.max(ws.radius_band ? ws.radius_band[1] : 0, ws.product.r, dep.r) + 0.05;
  const zLo = Math.min(ws.table_z, 0);
  const zHi = Math.max(ws.height_band ? ws.height_band[1] : 0, ws.product.top_z, dep.z) + 0.05;
  const k = Math.min((SIDE.width - 2 * SIDE.pad) / rMax, (SIDE.height - 2 * SIDE.pad) / (zHi - zLo));
  return { rMax, zLo, zHi, x: (r) => SIDE.pad + r * k, y: (z) => SIDE.height - SIDE.pad - (z - zLo) * k };
}

/** The band per height as one outline: out along r_max going up, back along r_min. */
function bandPoints(profile, s) {
  const out = profile.map((row) => `${s.x(row.r_max)},${s.y(row.z)}`);
  const back = [...profile].reverse().map((row) => `${s.x(row.r_min)},${s.y(row.z)}`);
  return [...out, ...back].join(" ");
}

/** A mark with its label (the product's top at its radius, or the deposit). */
function sideMark(id, label, x, y, shape) {
  return svgEl("g", { id }, shape, svgEl("text", { x, y, class: "ws-label", "text-anchor": "middle" }, label));
}

/** The tool-down workspace of a report (derived.workspace) as a side view with its caption. */
function workspaceFigure(ws) {
  if (!ws || !ws.profile) return null;
  const s = sideScale(ws);
  const dep = ws.deposit;
  const rows = ws.profile.map((row) => svgEl("line", { class: "ws-row", x1: s.x(row.r_min), x2: s.x(row.r_max),
    y1: s.y(row.z), y2: s.y(row.z) }, svgEl("title", {}, `z ${row.z} m: r ${row.r_min}..${row.r_max} m`)));
  const px = s.x(ws.product.r), py = s.y(ws.product.top_z), ground = s.y(ws.table_z);
  const svg = svgEl("svg", { id: "workspace-side", viewBox: `0 0 ${SIDE.width} ${SIDE.height}`,
    role: "img", "aria-label": "tool-down workspace, radius against height" },
  svgEl("line", { class: "ws-axis", x1: s.x(0), x2: s.x(s.rMax), y1: ground, y2: ground }),
  svgEl("line", { class: "ws-axis", x1: s.x(0), x2: s.x(0), y1: s.y(s.zLo), y2: s.y(s.zHi) }),
  svgEl("text", { class: "ws-label", x: s.x(s.rMax), y: ground + 26, "text-anchor": "end" }, `r ${s.rMax.toFixed(2)} m`),
  svgEl("text", { class: "ws-label", x: s.x(0) + 4, y: s.y(s.zHi) + 4 }, `z ${s.zHi.toFixed(2)} m`),
  ws.profile.length ? svgEl("polygon", { id: "workspace-band", class: "ws-band", points: bandPoints(ws.profile, s) }) : null,
  rows,
  sideMark("ws-product", "product", px, ground + 13,
    svgEl("line", { class: "ws-product", x1: px, x2: px, y1: ground, y2: py },
      svgEl("title", {}, `the product: ${ws.product.r} m out, its top ${ws.product.top_z} m up`))),
  dep ? sideMark("ws-deposit", "deposit", s.x(dep.r), s.y(dep.z) - 8,
    svgEl("rect", { class: "ws-deposit", x: s.x(dep.r) - 4, y: s.y(dep.z) - 4, width: 8, height: 8 },
      svgEl("title", {}, `the deposit: ${dep.r} m out, ${dep.z} m up`))) : null);
  const bands = ws.height_band
    ? `heights ${ws.height_band[0]}..${ws.height_band[1]} m, radii ${ws.radius_band[0]}..${ws.radius_band[1]} m`
    : "the cup reaches no point pointing straight down";
  return el("figure", { id: "workspace-figure", class: "workspace" }, svg,
    el("figcaption", {}, `Blue: where the cup reaches pointing straight down (${bands}), per height the `,
      `band of radii, measured towards the product (azimuth ${ws.azimuth_deg}°). Red: the product, `,
      `${ws.product.r} m out, its top ${ws.product.top_z} m up. `,
      dep ? `Green: the deposit, ${dep.r} m out and ${dep.z} m up at azimuth ${dep.azimuth_deg}°. ` : "",
      "Base frame, metres: r is the distance from the base's vertical axis, z the height in it."));
}

/** Per product, each placement the dry run picked it at: served, or the cause it was not. */
function servedTable(served) {
  const products = Object.entries(served || {});
  if (!products.length) return null;
  const where = (pl) => Object.entries(pl).map(([k, v]) => `${k} ${v}`).join(", ");
  return el("table", { id: "placements", class: "checks" },
    el("thead", {}, el("tr", {}, ["product", "placement (world frame offsets, m)", "served", "cause"].map((h) => el("th", {}, h)))),
    el("tbody", {}, products.flatMap(([product, entries]) => entries.map((e) =>
      el("tr", { class: `check ${e.ok ? "passed" : "failed"}`, title: e.detail || "" },
        el("td", {}, product), el("td", {}, where(e.placement)),
        el("td", { class: "result" }, e.ok ? "yes" : "no"), el("td", {}, e.ok ? "" : e.cause || "?"))))));
}
