"""The one writer of bedarmor's self-contained HTML pages (`reproduce`'s and `experiment`'s report.html):
figures embedded as base64 PNG, every text from a file or a run escaped."""

import base64
import html
from pathlib import Path

STYLE = """body { font-family: sans-serif; margin: 2em; max-width: 1200px; }
table { border-collapse: collapse; }
td, th { border: 1px solid #999; padding: 4px 8px; vertical-align: top; }
tr.holds td:last-child { background: #d8f0d8; } tr.fails td:last-child { background: #f4d0d0; }
tr.unjudged td:last-child { background: #eeeeee; }
figure { display: inline-block; margin: 1em; } img { max-width: 560px; }"""

# Counts the figures that rendered (data-figures, data-figures-rendered on <body>), for checks in a browser.
FIGURE_CHECK = """<script>
window.addEventListener("load", function () {
  var images = Array.prototype.slice.call(document.images);
  document.body.setAttribute("data-figures", images.length);
  var rendered = images.filter(function (i) { return i.complete && i.naturalWidth > 0; });
  document.body.setAttribute("data-figures-rendered", rendered.length);
});
</script>"""


def figure_html(path, caption):
    """One <figure>: the PNG at `path` embedded, with its (escaped) caption."""
    data = base64.b64encode(Path(path).read_bytes()).decode()
    text = html.escape(str(caption))
    image = f"<img alt='{text}' src='data:image/png;base64,{data}'>"
    return f"<figure>{image}<figcaption>{text}</figcaption></figure>"


def table_rows(rows, classes=None):
    """<tr> rows of escaped cells (rows: sequences of values; classes: a CSS class per row or None)."""
    classes = classes or [None] * len(rows)
    out = []
    for row, kind in zip(rows, classes):
        cells = "".join(f"<td>{html.escape(str(value))}</td>" for value in row)
        out.append(f"<tr class='{kind}'>{cells}</tr>" if kind else f"<tr>{cells}</tr>")
    return "\n".join(out)


def write_page(path, title, body):
    """Write a self-contained page: the title (escaped), the shared style, `body` (HTML the caller
    built from escaped parts) and the figure check."""
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>
{STYLE}
</style></head>
<body>
{body}
{FIGURE_CHECK}
</body></html>
"""
    Path(path).write_text(page)
    return Path(path)
