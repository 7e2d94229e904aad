"""The web client: a page served by the WebSocket transport (`smgdiff play`, `smgdiff serve`).

PAGE holds plain files (HTML, ES modules, the vendored three.js); nothing is built.
"""
from pathlib import Path

PAGE = Path(__file__).parent / "page"
