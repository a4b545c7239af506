"""Shared pieces of the HTML report pages: figures as PNG or SVG (bytes or data URI) and atomic page writes.

Every page is self-contained (figures embedded as data URIs or written beside it) and written atomically
(:func:`imod.io.atomic.atomic_path`), so an interrupted job never leaves a half page at its destination. PNGs
carry no ``Software`` metadata, so the same figure gives the same bytes.
"""

from __future__ import annotations

import base64
import io
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from imod.io.atomic import atomic_path  # noqa: E402

__all__ = ["PAGE_DPI", "PAGE_WIDTH_PX", "data_uri", "file_data_uri", "page_png_data_uri", "png_bytes",
           "png_data_uri", "svg_data_uri", "write_atomic"]

#: resolution of every report figure [dots per inch]
DPI = 110
#: width of the report pages' content [px] (the pages' CSS ``max-width``); page-width figures are this wide
PAGE_WIDTH_PX = 1200
#: resolution of the page-width figures [dots per inch]: a 12 in wide figure is PAGE_WIDTH_PX pixels
PAGE_DPI = 100


def png_bytes(fig, *, dpi: float = DPI, tight: bool = True) -> bytes:
    """Render a matplotlib figure as PNG bytes and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (closed on return; a pyplot figure or one made with :class:`matplotlib.figure.Figure`).
    dpi : float
        Resolution [dots per inch]; default ``DPI``.
    tight : bool
        Crop to the drawn artists (``bbox_inches="tight"``); False: exactly the figure size times ``dpi``.

    Returns
    -------
    bytes
        The PNG file content (no software metadata).
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight" if tight else None, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def page_png_data_uri(fig) -> str:
    """PNG data URI of a page-width figure (12 in wide): ``PAGE_DPI`` dots per inch, not cropped, so the image
    is ``PAGE_WIDTH_PX`` pixels wide and shown unscaled on the pages.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (closed on return), made ``PAGE_WIDTH_PX / PAGE_DPI`` inches wide.

    Returns
    -------
    str
        The data URI.
    """
    return data_uri(png_bytes(fig, dpi=PAGE_DPI, tight=False))


def svg_data_uri(svg: bytes | str) -> str:
    """``data:image/svg+xml;base64,...`` URI of an SVG document (for an ``<img>`` that scales to the page).

    Parameters
    ----------
    svg : bytes or str
        SVG file content (str: UTF-8 encoded).

    Returns
    -------
    str
        The data URI.
    """
    raw = svg.encode() if isinstance(svg, str) else svg
    return "data:image/svg+xml;base64," + base64.b64encode(raw).decode()


def data_uri(png: bytes) -> str:
    """``data:image/png;base64,...`` URI of PNG bytes.

    Parameters
    ----------
    png : bytes
        PNG file content.

    Returns
    -------
    str
        The data URI.
    """
    return "data:image/png;base64," + base64.b64encode(png).decode()


def file_data_uri(png_path: str | os.PathLike) -> str:
    """``data:image/png;base64,...`` URI of a PNG file (a page that embeds the figures it also writes beside it).

    Parameters
    ----------
    png_path : str or path-like
        The PNG file.

    Returns
    -------
    str
        The data URI.
    """
    with open(png_path, "rb") as fh:
        return data_uri(fh.read())


def png_data_uri(fig) -> str:
    """Render a matplotlib figure as a ``data:image/png;base64,...`` URI and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (closed on return).

    Returns
    -------
    str
        The data URI, for an ``<img src=...>`` of a self-contained page.
    """
    return data_uri(png_bytes(fig))


def write_atomic(path: str | os.PathLike, data: bytes | str) -> None:
    """Write text or bytes to ``path`` atomically (temporary file beside it, renamed when complete).

    Parameters
    ----------
    path : path-like
        Destination; its directory is created if needed.
    data : bytes or str
        Content (str is written as UTF-8 text).
    """
    with atomic_path(path) as tmp:
        if isinstance(data, bytes):
            Path(tmp).write_bytes(data)
        else:
            Path(tmp).write_text(data)
