"""Tables of figures read from the CSVs the project ships, at build time, so a page cannot drift from its data.

Two directives (MyST: a fenced block ```{name} path```, the path relative to the page):

``figures-table``
    One row per CSV row. Each content line names a column, its header and its Python format, separated by
    ``|``: ``ms_per_step | ms/step | {:,.1f}``. Options: ``:where: column=value`` keeps the rows that match.

``speed-accuracy-table``
    One scene of ``assets/speed_accuracy.csv`` (``:scene: NAME``): a row per kernel and smoothing-length factor
    with its particle counts, wall times and errors in order of resolution, and the convergence order that
    :func:`wsph.charts.convergence_orders` fits to them (the order the chart command prints).
"""

import csv

from docutils import nodes
from docutils.parsers.rst import directives
from sphinx.util.docutils import SphinxDirective

from wsph import charts


def _table(headers: list[str], rows: list[list[str]]) -> nodes.table:
    table = nodes.table(classes=["figures-table"])
    group = nodes.tgroup(cols=len(headers))
    table += group
    widths = [max(len(str(cell)) for cell in column) for column in zip(headers, *rows, strict=True)]
    group.extend(nodes.colspec(colwidth=width) for width in widths)

    def row(cells):
        line = nodes.row()
        for cell in cells:
            entry = nodes.entry()
            entry += nodes.paragraph(text=cell)
            line += entry
        return line

    head = nodes.thead()
    head += row(headers)
    body = nodes.tbody()
    body.extend(row(cells) for cells in rows)
    group += head
    group += body
    return table


class _CsvDirective(SphinxDirective):
    required_arguments = 1
    has_content = True

    def csv_path(self) -> str:
        _, path = self.env.relfn2path(self.arguments[0], self.env.docname)
        self.env.note_dependency(path)
        return path


class FiguresTable(_CsvDirective):
    option_spec = {"where": directives.unchanged}

    def run(self):
        with open(self.csv_path(), newline="") as f:
            rows = list(csv.DictReader(f))
        if "where" in self.options:
            column, value = (s.strip() for s in self.options["where"].split("=", 1))
            rows = [r for r in rows if r[column] == value]
        spec = [[s.strip() for s in line.split("|")] for line in self.content if line.strip()]
        if not rows or not spec or any(len(s) != 3 for s in spec):
            raise self.error(f"figures-table {self.arguments[0]}: no rows, or a column line is not "
                             "'column | header | format'")
        unknown = [s[0] for s in spec if s[0] not in rows[0]]
        if unknown:
            raise self.error(f"figures-table {self.arguments[0]}: no column {unknown}")

        def cell(value: str, fmt: str) -> str:
            try:
                return fmt.format(float(value))
            except ValueError:
                return value

        return [_table([s[1] for s in spec], [[cell(r[s[0]], s[2]) for s in spec] for r in rows])]


class SpeedAccuracyTable(_CsvDirective):
    has_content = False
    option_spec = {"scene": directives.unchanged_required}

    def run(self):
        scene = self.options["scene"]
        rows = [r for r in charts.read_rows(self.csv_path()) if r["scene"] == scene]
        if not rows:
            raise self.error(f"speed-accuracy-table: no rows of scene {scene!r} in {self.arguments[0]}")
        orders = charts.convergence_orders(rows)
        groups: dict = {}
        for r in rows:
            groups.setdefault((r["kernel"], r["h_factor"]), []).append(r)
        body = []
        for (kernel, h_factor), group in groups.items():
            group.sort(key=lambda r: r["particles"])
            order = orders.get((scene, kernel, h_factor))
            body.append([kernel, f"{h_factor:g}", " / ".join(f"{r['particles']:,}" for r in group),
                         " / ".join(f"{r['wall_time_s']:.3g}" for r in group),
                         " / ".join(f"{r['error']:.3g}" for r in group),
                         "" if order is None else f"{order:.2f}"])
        return [_table(["kernel", "h_factor", "particles", "wall time [s]", "error", "order"], body)]


def setup(app):
    app.add_directive("figures-table", FiguresTable)
    app.add_directive("speed-accuracy-table", SpeedAccuracyTable)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
