"""The reproduction report: one self-contained HTML page (figures embedded as data URIs)."""

from __future__ import annotations

import base64
import html
import json
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

import pandas as pd

from puppy_data.tempfiles import atomic_write

_STYLE = """
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 2em auto; padding: 0 1em; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 2em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 3px 7px; text-align: right; }
th { background: #f2f2f2; } td:first-child, th:first-child { text-align: left; }
img { max-width: 100%; border: 1px solid #eee; margin: 0.5em 0; }
.note { color: #555; font-size: 0.9em; } code { background: #f4f4f4; padding: 0 3px; }
.pass { color: #1a7f37; font-weight: bold; } .fail { color: #b42318; font-weight: bold; }
"""


def image_tag(path: str | os.PathLike[str], alt: str) -> str:
    """An <img> with the PNG or GIF embedded, so the page needs no other file."""
    path = Path(path)
    mime = "image/gif" if path.suffix.lower() == ".gif" else "image/png"
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img src="data:{mime};base64,{data}" alt="{html.escape(alt)}">'


def _plain(value):
    """numpy scalars to JSON."""
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"cannot write {type(value).__name__} as JSON")


def write_json(path: str | os.PathLike[str], data: Any) -> None:
    """``data`` as indented JSON (numpy scalars as numbers), written atomically."""
    with atomic_write(path) as f:
        f.write((json.dumps(data, indent=2, default=_plain) + "\n").encode("utf-8"))


def write_csv(path: str | os.PathLike[str], frame: pd.DataFrame, **to_csv: Any) -> None:
    """``frame.to_csv(path, **to_csv)``, written atomically."""
    with atomic_write(path) as f:
        frame.to_csv(f, **to_csv)


def table_html(frame: pd.DataFrame, *, floatfmt: str = "{:.3f}") -> str:
    return frame.to_html(index=False, border=0, na_rep="", float_format=floatfmt.format, escape=True)


def _mapping_table(mapping: Mapping[str, Any]) -> str:
    rows = "".join(f"<tr><td>{html.escape(str(k))}</td><td>{html.escape(str(v))}</td></tr>" for k, v in mapping.items())
    return f"<table><tr><th>name</th><th>value</th></tr>{rows}</table>"


def write_report(path: str | os.PathLike[str], *, title: str, sections: Sequence[tuple[str, str]],
                 parameters: Mapping[str, Any], versions: Mapping[str, str], timings: Mapping[str, float]) -> Path:
    """Write the report page: the sections (heading, HTML body) then parameters, versions and wall times."""
    timing = {k: f"{v:.1f} s" for k, v in timings.items()}
    body = [f"<h1>{html.escape(title)}</h1>"]
    for heading, content in sections:
        body.append(f"<h2>{html.escape(heading)}</h2>\n{content}")
    body.append("<h2>Parameters and seeds</h2>" + _mapping_table(parameters))
    body.append("<h2>Software</h2>" + _mapping_table(versions))
    body.append("<h2>Wall times</h2>" + _mapping_table(timing))
    page = (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{html.escape(title)}</title>"
            f"<style>{_STYLE}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")
    path = Path(path)
    with atomic_write(path) as f:
        f.write(page.encode("utf-8"))
    return path


__all__ = ["image_tag", "table_html", "write_report"]
