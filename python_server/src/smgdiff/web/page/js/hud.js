// The heads-up display (round trip, model time, batch, late frames, skill, ...) and the banner
// that says when the server is not reachable, was restarted, or refused the session.

const STATUS_TEXT = {
  connecting: () => "Connecting to the server…",
  unreachable: (detail) => `No server answers at ${detail.url}. Start one with \`make play\`; retrying…`,
  lost: () => "The connection to the server was lost; reconnecting…",
  restarted: () => "The server was restarted (or dropped the session): a new session began at the kick-off spot.",
  refused: (detail) => `The server refused the session: ${detail.code}: ${detail.message}`,
  throttled: (detail) => `The server held back this hello (${detail.message}); asking again in ${detail.wait_s.toFixed(1)} s…`,
  open: () => "",
};

export class Hud {
  constructor(hudElement, bannerElement) {
    this.element = hudElement;
    this.banner = bannerElement;
    this.lines = new Map();
  }

  // Shows one connection state; a notice about a restart stays a few seconds, then fades.
  status(state, detail = {}) {
    const text = (STATUS_TEXT[state] || (() => state))(detail);
    this.banner.textContent = text;
    this.banner.dataset.state = state;
    this.banner.hidden = text === "";
    clearTimeout(this.fade);
    if (state === "restarted") this.fade = setTimeout(() => { this.banner.hidden = true; }, 5000);
  }

  // `values`: label -> text, drawn in this order.
  update(values) {
    for (const [label, value] of Object.entries(values)) {
      let line = this.lines.get(label);
      if (!line) {
        line = document.createElement("div");
        line.innerHTML = "<span></span><b></b>";
        line.firstChild.textContent = label;
        this.element.append(line);
        this.lines.set(label, line);
      }
      line.lastChild.textContent = value;
    }
  }
}
