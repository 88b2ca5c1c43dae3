"""The whole report: its Markdown, and that Markdown as one self-contained HTML page (only the
subset this report writes; PNGs embedded as data URIs, inline CSS)."""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

import pandas as pd

from pipeline.stages.fit import SOURCE_SPEED_M_S

from .data import Study
from .sections import (alpha_section, assumptions_section, coefficients_section,
                       comparison_section, definitions_section, figures_section,
                       headline_section, metadata_section, tables_section, why_section)


def build_markdown(study: Study, samples: pd.DataFrame, headline: pd.DataFrame,
                   comparison, theta_deg: float, figures, out_dir: Path) -> str:
    """The whole report as Markdown."""
    speed = SOURCE_SPEED_M_S if SOURCE_SPEED_M_S in study.coefficients else (
        min(study.coefficients) if study.coefficients else None)
    lines = ["# Skid steering of the four-row tracked vehicle: study report", "",
             f"From the runs in `{study.source}`. Every number below is computed from those runs "
             "and the coefficients fitted from them; the source's values come from its published "
             "tables (`data/reference/paper_tables.csv`).", ""]
    lines += headline_section(headline, theta_deg, study.targets)
    lines += comparison_section(comparison)
    lines += why_section(samples, study.coefficients.get(speed), headline, speed)
    lines += alpha_section(study)
    lines += definitions_section()
    lines += figures_section(figures, out_dir)
    lines += coefficients_section(study)
    lines += assumptions_section()
    lines += metadata_section(study, samples)
    lines += tables_section(samples)
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# Markdown -> self-contained HTML

CSS = """body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1200px;
margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
table{border-collapse:collapse;margin:.8em 0;font-size:.85em}
th,td{border:1px solid #ccc;padding:.25em .55em;text-align:right}
th{background:#f2f2f2}tr:nth-child(even) td{background:#fafafa}
img{max-width:100%;border:1px solid #ddd}figure{margin:1em 0}
figcaption{font-size:.9em;color:#555}code{background:#f4f4f4;padding:0 .2em}
pre{background:#f4f4f4;padding:.8em;overflow:auto;font-size:.8em}
h1,h2,h3,h4{color:#123}h2{border-bottom:1px solid #ddd;padding-bottom:.2em}"""


def _inline(text: str) -> str:
    """Escape, then `code`, **bold** and *italic*."""
    text = html.escape(text, quote=False)
    text = re.sub(r"`([^`]+)`", r"<code>\1</code>", text)
    text = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", text)
    return re.sub(r"(?<![\w*])\*(?!\s)([^*]+?)\*(?![\w*])", r"<em>\1</em>", text)


def _table_html(rows: list[str]) -> str:
    """Markdown table rows (header, separator, body) as an HTML table."""
    cells = [[c.strip() for c in r.strip().strip("|").split("|")] for r in rows]
    head = "".join(f"<th>{_inline(c)}</th>" for c in cells[0])
    body = "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in row) + "</tr>"
                   for row in cells[2:])
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _image_html(line: str, base_dir: Path) -> str:
    """A Markdown image line as a figure with the PNG embedded as a data URI."""
    alt, src = re.fullmatch(r"!\[(.*)\]\((.*)\)", line.strip()).groups()
    data = base64.b64encode((base_dir / src).read_bytes()).decode("ascii")
    return (f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'
            "</figure>")


def markdown_to_html(text: str, base_dir: Path, title: str) -> str:
    """Convert this report's Markdown (headings, paragraphs, lists, tables, images, code
    blocks) to one HTML page with inline CSS and embedded images."""
    out, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("```"):
            j = next((k for k in range(i + 1, len(lines)) if lines[k].startswith("```")),
                     len(lines))
            out.append("<pre><code>" + html.escape("\n".join(lines[i + 1:j])) + "</code></pre>")
            i = j + 1
        elif m := re.match(r"^(#{1,6}) (.*)", line):
            out.append(f"<h{len(m.group(1))}>{_inline(m.group(2))}</h{len(m.group(1))}>")
            i += 1
        elif line.startswith("|"):
            j = i
            while j < len(lines) and lines[j].startswith("|"):
                j += 1
            out.append(_table_html(lines[i:j]))
            i = j
        elif line.startswith("!["):
            out.append(_image_html(line, base_dir))
            i += 1
        elif line.startswith("- "):
            items = []
            while i < len(lines) and (lines[i].startswith("- ") or
                                      (lines[i].startswith("  ") and items)):
                if lines[i].startswith("- "):
                    items.append(lines[i][2:])
                else:
                    items[-1] += " " + lines[i].strip()
                i += 1
            out.append("<ul>" + "".join(f"<li>{_inline(t)}</li>" for t in items) + "</ul>")
        elif not line.strip():
            i += 1
        else:
            para = []
            while i < len(lines) and lines[i].strip() and not re.match(r"^(#|\||!\[|- |```)",
                                                                        lines[i]):
                para.append(lines[i].strip())
                i += 1
            out.append(f"<p>{_inline(' '.join(para))}</p>")
    return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>\n"
            + "\n".join(out) + "\n</body></html>\n")
