"""How the results' records show themselves: a compact table in a terminal and in Jupyter.

:func:`text_table` and :func:`html_table` lay out the same rows (a title line, a header, cells
already formatted as text) for ``__repr__`` and ``_repr_html_``; every cell is HTML-escaped.
:func:`value_pm` writes a value with its error, rounded to the error's two significant digits.
"""

from __future__ import annotations

import html
import math

__all__ = ["Markup", "html_table", "text_table", "value_pm"]

#: Inline style of the HTML tables (Jupyter's own table style applies on top).
_STYLE = "border-collapse:collapse;font-size:90%;text-align:left"


def value_pm(value, stderr=None, digits=2):
    """`value` ± `stderr` as text, the value rounded to the error's significant digits.

    Parameters
    ----------
    value : float or None
        The value ("—" when None or not finite). [any]
    stderr : float or None, optional
        Its standard error (left out when None or not finite). [same unit]
    digits : int, optional
        Significant digits of the error (of the value when there is no error). [1]

    Returns
    -------
    str
    """
    if value is None or not math.isfinite(float(value)):
        return "—"
    value = float(value)
    if stderr is None or not math.isfinite(float(stderr)) or float(stderr) <= 0:
        return f"{value:.{digits + 2}g}"
    stderr = float(stderr)
    decimals = digits - 1 - math.floor(math.log10(stderr))
    if decimals > 0 and abs(value) < 1e5:
        return f"{value:.{decimals}f} ± {stderr:.{decimals}f}"
    return f"{value:.{max(digits + 1, 3)}g} ± {stderr:.{digits}g}"


def text_table(title, header, rows, notes=()):
    """Rows laid out in aligned columns under a title, for ``__repr__``.

    Parameters
    ----------
    title : str
        First line. [-]
    header : sequence of str
        Column names. [-]
    rows : sequence of sequence of str
        The cells. [-]
    notes : sequence of str, optional
        Lines after the table. [-]

    Returns
    -------
    str
    """
    cells = [list(map(str, header))] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = [title]
    if rows:
        lines += [
            "  " + "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
            for r in cells
        ]
    lines += [f"  {n}" for n in notes]
    return "\n".join(lines)


def html_table(title, header, rows, notes=()):
    """The same rows as an HTML table (escaped), for ``_repr_html_``.

    Parameters
    ----------
    title : str
        The table's caption. [-]
    header : sequence of str
        Column names. [-]
    rows : sequence of sequence of str
        The cells; a cell that is already HTML (another record's table) is passed as
        :class:`Markup`. [-]
    notes : sequence of str, optional
        Lines after the table. [-]

    Returns
    -------
    str
    """
    e = html.escape
    out = [
        f'<div class="washfit-repr"><table style="{_STYLE}">',
        f'<caption style="text-align:left;font-weight:bold">{e(title)}</caption>',
        "<thead><tr>" + "".join(f"<th>{e(str(h))}</th>" for h in header) + "</tr></thead>",
        "<tbody>",
    ]
    for r in rows:
        out.append("<tr>" + "".join(f"<td>{_cell(c)}</td>" for c in r) + "</tr>")
    out.append("</tbody></table>")
    out += [f"<p>{e(str(n))}</p>" for n in notes]
    out.append("</div>")
    return "\n".join(out)


class Markup(str):
    """A cell of :func:`html_table` that is HTML already (not escaped)."""


def _cell(c):
    return str(c) if isinstance(c, Markup) else html.escape(str(c))
