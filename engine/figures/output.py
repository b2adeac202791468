"""Writing a figure: the format by the file's extension, atomically, with its metadata.

PNG, SVG and PDF, each published atomically (:func:`cdyn.engine.io.publish.publishing`:
a temporary in the destination folder, the mode the umask allows, ``os.replace``): a
reader never sees half a figure, an earlier figure survives a failed write.
The PNG carries the figure's description (JSON) in its ``cdyn`` text chunk, which
``cdyn plot index`` reads; SVG and PDF carry the title and caption in their own metadata
fields. No timestamp is written, so the same inputs give the same bytes.
"""

from __future__ import annotations

import json
from pathlib import Path

from cdyn.engine.errors import UsageError
from cdyn.engine.io.publish import publishing

#: The formats a figure can be written in, by extension.
FORMATS = (".png", ".svg", ".pdf")
#: Fixed salt of the SVG element ids (random by default): reproducible SVG bytes.
SVG_HASH_SALT = "cdyn"


def _metadata(suffix: str, meta: dict) -> dict:
    """The metadata of each format (each backend accepts its own keys only)."""
    title, caption = meta.get("title", ""), meta.get("caption", "")
    if suffix == ".png":
        text = json.dumps(meta, ensure_ascii=True, sort_keys=True, default=float)
        return {"Title": title, "Software": "cdyn plot", "Description": caption,
                "cdyn": text}
    if suffix == ".svg":
        return {"Title": title, "Description": caption, "Creator": "cdyn plot",
                "Date": None}
    return {"Title": title, "Subject": caption, "Creator": "cdyn plot",
            "CreationDate": None}


def save_figure(fig, output: Path, plot: str, meta: dict, formats=FORMATS,
                dpi: float = 150) -> None:
    """Write ``fig`` to ``output`` in the format its extension names, atomically.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        Closed after the write (also when it fails).
    output : Path
    plot : str
        The plot's name, for messages.
    meta : dict
        ``title``, ``caption`` and whatever the index shows (PNG only).
    formats : tuple of str
        The extensions this plot may be written as.
    dpi : float
        Resolution of raster output (PNG).

    Raises
    ------
    UsageError
        An extension outside ``formats``, or the file cannot be written.
    """
    import matplotlib
    import matplotlib.pyplot as plt

    output = Path(output)
    suffix = output.suffix.lower()
    if suffix not in formats:
        plt.close(fig)
        wanted = (f"a {formats[0]} file name" if len(formats) == 1 else
                  f"a file name ending in {' or '.join(formats)}")
        raise UsageError(f"plot {plot}: -o {output}: expected {wanted}")
    try:
        with publishing(output, suffix) as tmp, \
                matplotlib.rc_context({"svg.hashsalt": SVG_HASH_SALT}):
            fig.savefig(tmp, format=suffix[1:], dpi=dpi, metadata=_metadata(suffix, meta))
    finally:
        plt.close(fig)
