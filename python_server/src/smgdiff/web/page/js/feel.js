// The live control-feel panel: one control per ControlFeel field, built from the field list the
// server sends (`welcome.feel_schema`, protocol 1.1: name, type, unit, range, default, help), so
// the page repeats no range. A 1.0 server sends no schema; the panel then offers the fields that
// `welcome.feel` holds, each number on a slider from 0 to three times its value, and says so.

// What the page asks for in hello on top of the server's defaults: a player wants the ball back
// after a shot, so the ball returns by itself once it is out of play (a shot's ball once it has
// landed; the server's default is "off", so that older clients and recordings play as they did;
// protocol 1.2).
export const PAGE_FEEL = { ball_return: "auto" };

// Presets as changes from the server's defaults; clamped to the schema's ranges before sending.
export const PRESETS = {
  default: { ...PAGE_FEEL },
  snappy: { ...PAGE_FEEL, acceleration: 8.0, deceleration: 10.0, turn_rate: 7.0, apply_frames: 8, hfte_bias: 0.6 },
  heavy: { ...PAGE_FEEL, acceleration: 2.5, deceleration: 3.5, turn_rate: 2.5, apply_frames: 20, hfte_bias: 0.3 },
};

// The editable fields: [{name, type, min, max, unit, options, help, default}] with type one of
// "float", "int", "str", "speeds"; `fromSchema` is false when they were guessed from the values.
export function feelFields(welcome) {
  if (Array.isArray(welcome.feel_schema)) return { fields: welcome.feel_schema, fromSchema: true };
  const fields = Object.entries(welcome.feel).map(([name, value]) => {
    if (name === "speeds") {
      const fastest = Math.max(...Object.values(value).map((pair) => pair[1]));
      return { name, type: "speeds", min: 0, max: Math.ceil(fastest * 1.5), default: value, help: "" };
    }
    if (typeof value === "number") {
      return { name, type: Number.isInteger(value) ? "int" : "float", min: 0, max: value > 0 ? value * 3 : 1,
               default: value, help: "" };
    }
    return { name, type: "str", options: [value], default: value, help: "" };
  });
  return { fields, fromSchema: false };
}

const clamp = (value, field) => Math.min(field.max ?? value, Math.max(field.min ?? value, value));

// `changes` with only the fields the server lists, numbers inside their ranges.
export function clampFeel(changes, fields) {
  const byName = new Map(fields.map((field) => [field.name, field]));
  const clamped = {};
  for (const [name, value] of Object.entries(changes)) {
    const field = byName.get(name);
    if (!field) continue;
    if (field.type === "float") clamped[name] = clamp(value, field);
    else if (field.type === "int") clamped[name] = Math.round(clamp(value, field));
    else if (field.type === "speeds") {
      clamped[name] = Object.fromEntries(Object.entries(value).map(([skill, [slowest, fastest]]) => {
        const low = clamp(slowest, field);
        return [skill, [low, Math.max(low, clamp(fastest, field))]];
      }));
    } else if (field.type === "str" && (!field.options || field.options.includes(value))) clamped[name] = value;
  }
  return clamped;
}

// The preset's whole feel: every field's default, with the preset's changes on top.
export function presetFeel(name, fields) {
  const defaults = Object.fromEntries(fields.filter((field) => "default" in field)
    .map((field) => [field.name, field.default]));
  return clampFeel({ ...defaults, ...PRESETS[name] }, fields);
}

const stepOf = (field) => (field.type === "int" ? 1 : ((field.max ?? 1) - (field.min ?? 0)) / 200);

// The panel in `container`. `send(changes)` is called with one field's change as the user moves
// a control; `show(feel)` puts the server's acknowledged feel back into the controls.
export class FeelPanel {
  constructor(container, welcome, send) {
    const { fields, fromSchema } = feelFields(welcome);
    this.fields = fields;
    this.send = send;
    this.inputs = new Map();     // name -> [input, ...] ([slowest, fastest] per skill for speeds)
    container.replaceChildren();
    if (!fromSchema) {
      const note = document.createElement("p");
      note.className = "note";
      note.textContent = "This server sends no feel schema (protocol 1.0): ranges are guessed from the values.";
      container.append(note);
    }
    const presets = document.createElement("div");
    presets.className = "presets";
    for (const name of Object.keys(PRESETS)) {
      const button = document.createElement("button");
      button.textContent = name;
      button.dataset.preset = name;
      button.addEventListener("click", () => this.send(presetFeel(name, this.fields)));
      presets.append(button);
    }
    container.append(presets);
    for (const field of fields) container.append(this.row(field, welcome.feel[field.name]));
    this.status = document.createElement("p");
    this.status.className = "feel-status";
    container.append(this.status);
  }

  row(field, value) {
    const row = document.createElement("label");
    row.className = "feel-row";
    row.title = field.help || "";
    const name = document.createElement("span");
    name.textContent = field.name.replaceAll("_", " ") + (field.unit ? ` (${field.unit})` : "");
    row.append(name);
    if (field.type === "speeds") {
      const table = document.createElement("div");
      table.className = "speeds";
      const inputs = {};
      for (const [skill, pair] of Object.entries(value || {})) {
        const label = document.createElement("span");
        label.textContent = skill;
        const sliders = pair.map((speed) => this.slider(field, speed, () => {
          const current = inputs[skill].map((input) => Number(input.value));
          this.send({ speeds: { [skill]: clampFeel({ speeds: { [skill]: current } }, [field]).speeds[skill] } });
        }));
        inputs[skill] = sliders;
        table.append(label, ...sliders.map((slider) => slider.parentElement));
      }
      this.inputs.set(field.name, inputs);
      row.append(table);
    } else if (field.type === "str") {
      const select = document.createElement("select");
      for (const option of field.options || [value]) select.append(new Option(option, option));
      select.value = value;
      select.name = field.name;
      select.addEventListener("change", () => this.send({ [field.name]: select.value }));
      this.inputs.set(field.name, select);
      row.append(select);
    } else if (field.type === "float" || field.type === "int") {
      const slider = this.slider(field, value, () => this.send(clampFeel({ [field.name]: Number(slider.value) }, [field])));
      slider.name = field.name;
      this.inputs.set(field.name, slider);
      row.append(slider.parentElement);
    } else {
      const unknown = document.createElement("em");
      unknown.textContent = "(this page cannot edit this field)";
      row.append(unknown);
    }
    return row;
  }

  slider(field, value, changed) {
    const wrap = document.createElement("span");
    wrap.className = "slider";
    const input = document.createElement("input");
    Object.assign(input, { type: "range", min: field.min ?? 0, max: field.max ?? 1, step: stepOf(field), value });
    const shown = document.createElement("output");
    shown.textContent = format(value);
    input.addEventListener("input", () => { shown.textContent = format(Number(input.value)); });
    input.addEventListener("change", changed);
    wrap.append(input, shown);
    return input;
  }

  // The feel the server acknowledged (`configured.feel` or `welcome.feel`).
  show(feel, message = "") {
    for (const [name, input] of this.inputs) {
      const value = feel[name];
      if (value === undefined) continue;
      if (name === "speeds") {
        for (const [skill, sliders] of Object.entries(input)) {
          (value[skill] || []).forEach((speed, end) => setSlider(sliders[end], speed));
        }
      } else if (input.type === "range") setSlider(input, value);
      else input.value = value;
    }
    this.status.textContent = message;
  }
}

function setSlider(input, value) {
  input.value = value;
  input.nextElementSibling.textContent = format(value);
}

function format(value) {
  if (typeof value !== "number") return String(value);
  return Number.isInteger(value) ? String(value) : value.toFixed(2);
}
