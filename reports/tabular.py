"""Plain tables as text: Markdown pipe tables, LaTeX booktabs tabulars and table floats, escaping for both, and
`SimpleTable` (a header + rows table such as the aggregates) written with them.

The writers take cells as they are to be printed: a caller escapes plain text (`md_escape`, `tex_escape`) and
passes LaTeX it wrote itself (``$\\pm$``, ``\\textbf{...}``) unchanged.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass, field

_TEX_ESCAPES = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
                "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
                "°": r"$^\circ$", "†": r"$^\dagger$", "±": r"$\pm$", "—": r"\textemdash{}", "≥": r"$\geq$",
                "‡": r"$^\ddagger$", "§": r"\S{}"}


def tex_escape(text: str) -> str:
    """Plain text made safe for LaTeX (underscores, ampersands, degrees, daggers ...)."""
    return "".join(_TEX_ESCAPES.get(ch, ch) for ch in text)


def md_escape(text: str) -> str:
    """Plain text made safe for a Markdown table cell (``|`` escaped)."""
    return text.replace("|", "\\|")


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]], notes: Sequence[str] = ()) -> str:
    """A GitHub pipe table (first column left, the others centred), then ``notes`` as a bullet list below."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] + [":---:"] * (len(header) - 1)) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    out = "\n".join(lines)
    if notes:
        out += "\n\n" + "\n".join(f"- {n}" for n in notes)
    return out + "\n"


def latex_tabular(header: Sequence[str], *blocks: Sequence[Sequence[str]], footer: Sequence[str] = ()) -> str:
    """A booktabs tabular (first column left, the others centred): the header, a ``\\midrule``, then the blocks
    of rows with a ``\\midrule`` between two blocks; each ``footer`` line (LaTeX) spans the width below the rule."""
    lines = [f"\\begin{{tabular}}{{l{'c' * (len(header) - 1)}}}", r"\toprule", " & ".join(header) + r" \\",
             r"\midrule"]
    for b, block in enumerate(blocks):
        if b:
            lines.append(r"\midrule")
        lines += [" & ".join(row) + r" \\" for row in block]
    lines.append(r"\bottomrule")
    lines += [f"\\multicolumn{{{len(header)}}}{{l}}{{\\footnotesize {line}}} \\\\" for line in footer]
    lines.append(r"\end{tabular}")
    return "\n".join(lines)


def latex_float(body: str, caption: str, label: str = "", placement: str = "t", size: str = "") -> str:
    """``body`` in a centred table float at ``placement``, with a font ``size`` command (``\\scriptsize``) if
    given, the ``caption`` (LaTeX) and a ``\\label`` if given."""
    return "\n".join([f"\\begin{{table}}[{placement}]", *([size] if size else []), r"\centering",
                      f"\\caption{{{caption}}}", *([f"\\label{{{label}}}"] if label else []), body,
                      r"\end{table}"])


@dataclass
class SimpleTable:
    """A plain header + rows table (aggregates, normalised ablations) rendered like the result tables."""

    name: str
    header: list[str]
    rows: list[list[str]]
    notes: list[str] = field(default_factory=list)
    caption: str = ""
    mark_notes: list[str] = field(default_factory=list)
    """Legend lines of the rows' marks (‡, §): after the notes in Markdown, under the bottom rule in LaTeX."""

    def to_markdown(self) -> str:
        return markdown_table([md_escape(h) for h in self.header],
                              [[md_escape(x) for x in row] for row in self.rows], self.notes + self.mark_notes)

    def to_latex(self) -> str:
        body = latex_tabular([tex_escape(h) for h in self.header], [[tex_escape(x) for x in row] for row in self.rows],
                             footer=[tex_escape(n) for n in self.mark_notes])
        if self.caption:
            body = latex_float(body, tex_escape(self.caption))
        return body + "\n"

    def to_csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.header)
        w.writerows(self.rows)
        return buf.getvalue()
