"""Drawn block diagram of a :class:`~imod.integrated.ports.Model` with signal sizes (paper Figs. 3-5 style).

The paper's Simulink diagrams label every signal line with its vector size: ``40`` for one arm's beam
vector ``z`` (``3 + N``, ``N = 37``), ``80`` for the two arms' ``z1, z2``, ``48`` for the mirror DOFs and
``4{44}`` for the disturbance bus of 44 elements split into four groups (Wilhelm et al. 2002,
Sect. 3.2.3). Here:

- each block is a box coloured by its kind, showing its name, kind and rate(s);
- each line is labelled with its size (``n``; ``g{n}`` for a port declaring ``g`` groups, as in the
  paper; ``k×n`` when a block of multiplicity ``k`` or ``k`` collapsed copies drive it) and coloured
  by its rate (legend);
- blocks are placed in topological layers from left to right; loops are cut where the actuator side
  re-enters the plant/optics, and those feedback edges are routed back underneath their subsystem;
- each group (``"arm0"``) is a horizontal band framed by a dashed box; ungrouped blocks (fringe
  sensor, OPD controller) sit in a band in the middle;
- with ``collapse=True``, groups with identical internal structure (more than two of them) are drawn
  once in full and the others as one box, e.g. ``arms 1-7 (same as arm0)``, which keeps 8 arms legible.

Written with matplotlib's object API (no pyplot state), atomically (:func:`imod.io.atomic.atomic_path`), as SVG
(the report pages embed it scaled to the page width) or PNG.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field

import matplotlib
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import FancyBboxPatch, Patch, Rectangle

from imod.integrated.ports import Model, Port, WiringError
from imod.io.atomic import atomic_path

__all__ = ["KIND_COLOURS", "draw_block_diagram", "layout", "signal_label"]

KIND_COLOURS = {
    "disturbance": "#f4cccc",
    "plant": "#cfe2f3",
    "optics": "#d9ead3",
    "sensor": "#fff2cc",
    "controller": "#ead1dc",
    "actuator": "#fce5cd",
    "rate_transition": "#eeeeee",
    "sum": "#ffffff",
    "output": "#d0e0e3",
    "subsystem": "#e6e6e6",
}
"""Box fill colour per block kind (``"subsystem"``: a box standing for collapsed groups)."""

_RATE_COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:olive")

# geometry, in figure inches (assumption: chosen for legibility at 110 dpi)
_BOX_W = 2.0
_GAP_X = 1.5
_GAP_Y = 0.55
_LANE = 0.22
_BAND_GAP = 0.55
_MARGIN = 0.25
_X0 = 0.9  # left edge of the first column (room for the group frames)


def _short_rate(rate_hz: float) -> str:
    return f"{rate_hz / 1000:g} kHz" if rate_hz >= 1000 else f"{rate_hz:g} Hz"


def signal_label(port: Port, multiplicity: int = 1) -> str:
    """Size label of a signal line: ``"40"``, ``"4{44}"`` (4 groups, 44 elements), ``"2×40"`` (2 copies)."""
    base = f"{len(port.groups)}{{{port.size}}}" if port.groups else str(port.size)
    return f"{multiplicity}×{base}" if multiplicity > 1 else base


@dataclass
class _Node:
    key: str
    title: str
    kind: str
    group: str
    band: str
    multiplicity: int
    info: str
    in_ports: list[str] = field(default_factory=list)
    out_ports: list[str] = field(default_factory=list)


@dataclass
class _Edge:
    src: str
    dst: str
    src_ports: list[str]
    dst_ports: list[str]
    ports: list[Port]
    widths: list[int]
    mults: list[int]
    feedback: bool = False

    @property
    def rate_hz(self) -> float:
        return self.ports[0].rate_hz

    @property
    def label(self) -> str:
        n = len(self.ports)
        p0 = self.ports[0]
        same = all((p.size, p.groups) == (p0.size, p0.groups) for p in self.ports) and len(set(self.mults)) == 1
        if n == 1:
            text = signal_label(p0, self.mults[0])
        elif same:
            text = signal_label(p0, n * self.mults[0])
        else:
            text = str(sum(self.widths))
        return f"{p0.label}: {text}" if p0.label else text


def _signature(model: Model, group: str, names: list[str]) -> str:
    """Structure of a group with its own name replaced, to find identical groups."""
    blocks = []
    for n in names:
        b = model.blocks[n]
        blocks.append(
            [n.replace(group, "{g}"), b.kind, b.multiplicity, b.params,
             [p.to_dict() for p in b.inputs.values()], [p.to_dict() for p in b.outputs.values()]]
        )
    members = set(names)
    internal = sorted(
        [c.src.replace(group, "{g}"), c.dst.replace(group, "{g}")]
        for c in model.connections
        if c.src.rsplit(".", 1)[0] in members and c.dst.rsplit(".", 1)[0] in members
    )
    return json.dumps([blocks, internal], sort_keys=True, default=str)


def _range_title(groups: list[str], first: str) -> str:
    parsed = [re.fullmatch(r"(.*?)(\d+)", g) for g in groups]
    if all(parsed) and len({m.group(1) for m in parsed}) == 1:
        nums = [int(m.group(2)) for m in parsed]
        prefix = parsed[0].group(1)
        if nums == list(range(nums[0], nums[0] + len(nums))):
            return f"{prefix}s {nums[0]}-{nums[-1]}\n(same as {first})"
    return f"{', '.join(groups)}\n(same as {first})"


def _display_name(name: str, group: str) -> str:
    return name[len(group) + 1:] if group and name.startswith(group + ".") else name


def _block_info(block) -> str:
    if block.kind == "rate_transition" and "method" in block.params:
        (ip,), (op,) = block.inputs.values(), block.outputs.values()
        return f"{_short_rate(ip.rate_hz)} → {_short_rate(op.rate_hz)} {block.params['method']}"
    rates = sorted({p.rate_hz for p in [*block.inputs.values(), *block.outputs.values()]}, reverse=True)
    return " / ".join(_short_rate(r) for r in rates)


def _build_view(model: Model, collapse: bool) -> tuple[dict[str, _Node], list[_Edge], list[str]]:
    """Display nodes and (merged) edges; returns the frame groups drawn in full as the third item."""
    groups = {g: names for g, names in model.groups().items() if g}
    collapsed_of: dict[str, str] = {}  # group -> collapsed node key
    collapsed_title: dict[str, str] = {}
    if collapse:
        clusters: dict[str, list[str]] = {}
        for g, names in groups.items():
            clusters.setdefault(_signature(model, g, names), []).append(g)
        for members in clusters.values():
            if len(members) > 2:
                key = f"__collapsed__{members[1]}"
                collapsed_title[key] = _range_title(members[1:], members[0])
                for g in members[1:]:
                    collapsed_of[g] = key
    nodes: dict[str, _Node] = {}
    block_node: dict[str, str] = {}
    for b in model.blocks.values():
        if b.group in collapsed_of:
            key = collapsed_of[b.group]
            block_node[b.name] = key
            if key not in nodes:
                n_copies = sum(1 for g in collapsed_of.values() if g == key)
                nodes[key] = _Node(key, collapsed_title[key], "subsystem", "", key, n_copies, "")
            continue
        block_node[b.name] = b.name
        title = _display_name(b.name, b.group) + (f" ×{b.multiplicity}" if b.multiplicity > 1 else "")
        nodes[b.name] = _Node(b.name, title, b.kind, b.group, b.group, b.multiplicity, _block_info(b),
                              list(b.inputs), list(b.outputs))
    merged: dict[tuple, _Edge] = {}
    for c in model.connections:
        sb, sp = model.resolve(c.src)
        db, _ = model.resolve(c.dst)
        s_node, d_node = block_node[sb.name], block_node[db.name]
        s_coll, d_coll = s_node.startswith("__collapsed__"), d_node.startswith("__collapsed__")
        if s_coll and s_node == d_node:
            continue  # internal to the collapsed copies: drawn once in the representative group
        s_port = c.src.replace(sb.group, "{g}") if s_coll else c.src.rsplit(".", 1)[1]
        d_port = c.dst.replace(db.group, "{g}") if d_coll else c.dst.rsplit(".", 1)[1]
        key = (s_node, "*" if d_coll and not s_coll else s_port, d_node, "*" if s_coll and not d_coll else d_port)
        e = merged.get(key)
        if e is None:
            e = merged[key] = _Edge(s_node, d_node, [], [], [], [], [])
        if s_port not in e.src_ports:
            e.src_ports.append(s_port)
        if d_port not in e.dst_ports:
            e.dst_ports.append(d_port)
        e.ports.append(sp)
        e.widths.append(sp.size * sb.multiplicity)
        e.mults.append(sb.multiplicity)
        if s_coll and s_port not in nodes[s_node].out_ports:
            nodes[s_node].out_ports.append(s_port)
        if d_coll and d_port not in nodes[d_node].in_ports:
            nodes[d_node].in_ports.append(d_port)
    frames = [g for g in groups if g not in collapsed_of]
    return nodes, list(merged.values()), frames


_CYCLE_BREAK_PRIORITY = {
    "disturbance": 0, "plant": 0, "subsystem": 0, "optics": 1, "sum": 2, "sensor": 3, "output": 4,
    "rate_transition": 5, "controller": 6, "actuator": 7,
}
"""Where a loop is cut for drawing: the edge entering the plant/optics (from the actuator side) becomes the
feedback edge, as in the paper's diagrams (Figs. 4-5: disturbances and plant left, controllers right)."""


def _mark_feedback(nodes: dict[str, _Node], edges: list[_Edge]) -> None:
    """Mark feedback edges by greedy cycle removal (Eades-style topological sort).

    Nodes whose predecessors are all placed are placed in insertion order; when every remaining node waits
    on an unplaced predecessor (a loop), the waiting node with a placed predecessor of the lowest
    :data:`_CYCLE_BREAK_PRIORITY` (plant first, actuator last; ties: insertion order) is placed and its
    edges from unplaced nodes become feedback edges. A box standing for collapsed groups is a source (its
    inputs are feedback edges), as the arms are at the left of the paper's Fig. 3. Kept edges go from
    earlier to later placed nodes, so they form a DAG.
    """
    order = {k: i for i, k in enumerate(nodes)}
    incoming: dict[str, list[_Edge]] = {k: [] for k in nodes}
    outgoing: dict[str, list[_Edge]] = {k: [] for k in nodes}
    for e in edges:
        e.feedback = e.src == e.dst
        if not e.feedback:
            incoming[e.dst].append(e)
            outgoing[e.src].append(e)
    for k, n in nodes.items():  # collapsed copies of a group: drawn at the left, their inputs fed back
        if n.kind == "subsystem":
            for e in incoming[k]:
                e.feedback = True
                outgoing[e.src].remove(e)
            incoming[k] = []
    waiting = {k: len(incoming[k]) for k in nodes}
    placed: set[str] = set()
    while len(placed) < len(nodes):
        ready = [k for k in nodes if k not in placed and waiting[k] == 0]
        if not ready:
            started = [k for k in nodes if k not in placed and any(e.src in placed for e in incoming[k])]
            cand = started or [k for k in nodes if k not in placed]
            pick = min(cand, key=lambda k: (_CYCLE_BREAK_PRIORITY.get(nodes[k].kind, 4), order[k]))
            for e in incoming[pick]:
                if e.src not in placed:
                    e.feedback = True
                    outgoing[e.src].remove(e)
            waiting[pick] = 0
            ready = [pick]
        for k in ready:
            placed.add(k)
            for e in outgoing[k]:
                waiting[e.dst] -= 1


def layout(model: Model, *, collapse: bool = True) -> dict[str, int]:
    """Topological layer (column, 0 = left) of every displayed node, after collapsing identical groups.

    Feedback edges (see :func:`_mark_feedback`) are ignored; every other edge goes strictly to the right.
    """
    nodes, edges, _ = _build_view(model, collapse)
    _mark_feedback(nodes, edges)
    return _layers(nodes, edges)


def _layers(nodes: dict[str, _Node], edges: list[_Edge]) -> dict[str, int]:
    preds: dict[str, list[str]] = {k: [] for k in nodes}
    for e in edges:
        if not e.feedback:
            preds[e.dst].append(e.src)
    layer: dict[str, int] = {}

    def visit(k: str) -> int:  # longest path from a source; acyclic after removing back edges
        if k not in layer:
            layer[k] = 0
            layer[k] = max((visit(p) + 1 for p in preds[k]), default=0)
        return layer[k]

    for k in nodes:
        visit(k)
    return layer


def _node_height(n: _Node) -> float:
    return max(0.95, 0.3 * (max(len(n.in_ports), len(n.out_ports)) + 1))


def _band_order(nodes: dict[str, _Node]) -> list[str]:
    """Bands (groups) in order of appearance, the ungrouped band in the middle."""
    bands: list[str] = []
    for n in nodes.values():
        if n.band not in bands:
            bands.append(n.band)
    if "" in bands and len(bands) > 2:
        bands.remove("")
        bands.insert(len(bands) // 2, "")
    return bands


def _order_cells(nodes: dict[str, _Node], edges: list[_Edge], layer: dict[str, int],
                 bands: list[str]) -> dict[tuple[str, int], list[str]]:
    """Rows within each (band, layer) cell, ordered by the barycentre of their neighbours (two sweeps)."""
    n_layers = max(layer.values()) + 1
    cells: dict[tuple[str, int], list[str]] = {}
    for k, n in nodes.items():
        cells.setdefault((n.band, layer[k]), []).append(k)
    nb_pred: dict[str, list[str]] = {k: [] for k in nodes}
    nb_succ: dict[str, list[str]] = {k: [] for k in nodes}
    for e in edges:  # only neighbours in the same band, so identical groups get identical orderings
        if not e.feedback and nodes[e.src].band == nodes[e.dst].band:
            nb_pred[e.dst].append(e.src)
            nb_succ[e.src].append(e.dst)

    def coord(k: str) -> float:  # row within its (band, layer) cell
        return float(cells[(nodes[k].band, layer[k])].index(k))

    for neighbours, order in ((nb_pred, range(n_layers)), (nb_succ, range(n_layers - 1, -1, -1))) * 2:
        for li in order:
            for b in bands:
                ks = cells.get((b, li))
                if not ks or len(ks) < 2:
                    continue
                bary = {k: (sum(coord(p) for p in neighbours[k]) / len(neighbours[k]) if neighbours[k] else coord(k))
                        for k in ks}
                ks.sort(key=lambda k: bary[k])
    return cells


@dataclass
class _Geometry:
    """Positions of the drawn diagram (y grows downwards; the axes are inverted)."""

    nodes: dict[str, _Node]
    layer: dict[str, int]
    top: dict[str, float] = field(default_factory=dict)
    band_extent: dict[str, tuple[float, float]] = field(default_factory=dict)
    lane_y0: dict[str, float] = field(default_factory=dict)
    fb_band: dict[int, str] = field(default_factory=dict)    # feedback edge index -> band of its lane
    lane_of: dict[int, int] = field(default_factory=dict)    # feedback edge index -> lane in its band
    height: float = 0.0
    width: float = 0.0

    @property
    def pitch_x(self) -> float:
        return _BOX_W + _GAP_X

    def box(self, k: str) -> tuple[float, float, float, float]:
        x = _X0 + self.layer[k] * self.pitch_x
        return x, self.top[k], _BOX_W, _node_height(self.nodes[k])

    def anchor(self, k: str, ports: list[str], side: str) -> tuple[float, float]:
        x, t, w, h = self.box(k)
        plist = self.nodes[k].in_ports if side == "in" else self.nodes[k].out_ports
        ys = [t + (plist.index(p) + 1) * h / (len(plist) + 1) for p in ports if p in plist] or [t + h / 2]
        return (x if side == "in" else x + w), sum(ys) / len(ys)

    def corridor(self, l_src: int, l_dst: int, y0: float, y1: float) -> float:
        """A y for the horizontal run across the layers strictly between l_src and l_dst that hits no box."""
        between = [self.box(k) for k in self.nodes if l_src < self.layer[k] < l_dst]

        def free(yc: float) -> bool:
            return all(not (t - 0.1 <= yc <= t + h + 0.1) for _, t, _, h in between)

        if free(y0):
            return y0
        cands = [t - _GAP_Y / 2 for _, t, _, _ in map(self.box, self.nodes)] + [t + h + _GAP_Y / 2 for _, t, _, h in
                                                                                map(self.box, self.nodes)]
        cands = [c for c in cands if free(c)] or [y0]
        return min(cands, key=lambda c: (abs(c - y1) + abs(c - y0), c))


def _geometry(nodes: dict[str, _Node], edges: list[_Edge], layer: dict[str, int], title: str) -> _Geometry:
    """Vertical geometry: rows per band, feedback lanes under each band, band extents, figure size."""
    bands = _band_order(nodes)
    band_rank = {b: i for i, b in enumerate(bands)}
    cells = _order_cells(nodes, edges, layer, bands)
    geo = _Geometry(nodes, layer)
    lanes: dict[str, int] = dict.fromkeys(bands, 0)
    for i, e in enumerate(edges):
        if e.feedback:
            b = max(nodes[e.src].band, nodes[e.dst].band, key=lambda x: band_rank[x])
            geo.fb_band[i] = b
            geo.lane_of[i] = lanes[b]
            lanes[b] += 1
    y = _MARGIN + (0.5 if title else 0.0)
    for b in bands:
        y0 = y
        n_rows = max(len(ks) for (bb, _), ks in cells.items() if bb == b)
        for r in range(n_rows):
            row = [k for (bb, _), ks in cells.items() if bb == b for k in ks[r:r + 1]]
            pitch = max(_node_height(nodes[k]) for k in row)
            for k in row:
                geo.top[k] = y + (pitch - _node_height(nodes[k])) / 2
            y += pitch + _GAP_Y
        geo.lane_y0[b] = y - _GAP_Y + 0.3
        y = geo.lane_y0[b] + lanes[b] * _LANE + 0.1
        geo.band_extent[b] = (y0, y)
        y += _BAND_GAP
    geo.height = y + 0.4
    n_layers = max(layer.values()) + 1
    geo.width = _X0 + n_layers * geo.pitch_x - _GAP_X + _X0
    return geo


def _draw_frames(ax, geo: _Geometry, frames: list[str]) -> None:
    """Dashed frames around the full-drawn groups (collapsed summary boxes get their own dashed frame)."""
    for g in frames:
        ks = [k for k, n in geo.nodes.items() if n.group == g]
        if not ks:
            continue
        x0 = min(geo.box(k)[0] for k in ks) - 0.55
        x1 = max(geo.box(k)[0] + _BOX_W for k in ks) + 0.55
        y0, y1 = geo.band_extent[g]
        ax.add_patch(Rectangle((x0, y0 - 0.2), x1 - x0, y1 - y0 + 0.2, fill=False, ls="--", lw=1.0,
                               ec="0.35", zorder=0))
        ax.text(x0 + 0.08, y0 - 0.17, g, fontsize=8, style="italic", va="top", color="0.25", zorder=0)


def _edge_path(geo: _Geometry, i: int, e: _Edge, gap_index: dict[int, int], gap_count: dict[int, int]):
    """Polyline of edge ``i`` and the position of its label."""
    layer = geo.layer
    x0, y0 = geo.anchor(e.src, e.src_ports, "out")
    x1, y1 = geo.anchor(e.dst, e.dst_ports, "in")
    if e.feedback:
        yl = geo.lane_y0[geo.fb_band[i]] + geo.lane_of[i] * _LANE
        xa = x0 + 0.18 + 0.07 * geo.lane_of[i]
        xb = x1 - 0.18 - 0.07 * geo.lane_of[i]
        return [(x0, y0), (xa, y0), (xa, yl), (xb, yl), (xb, y1), (x1, y1)], xb + 0.1, yl
    n_gap = gap_count[layer[e.dst]]
    off = (gap_index[i] - (n_gap - 1) / 2) * min(0.12, 0.9 / max(n_gap, 1))
    xm = x1 - _GAP_X / 2 + off
    yc = geo.corridor(layer[e.src], layer[e.dst], y0, y1)
    if abs(yc - y0) > 1e-6:  # a box is in the way at y0: leave through the first gap
        xa = x0 + 0.3 + 0.5 * (off + 0.45)
        pts = [(x0, y0), (xa, y0), (xa, yc), (xm, yc), (xm, y1), (x1, y1)]
    elif abs(y1 - y0) > 1e-6:
        pts = [(x0, y0), (xm, y0), (xm, y1), (x1, y1)]
    else:
        pts = [(x0, y0), (x1, y1)]
    return pts, x0 + 0.1, y0


def _draw_edges(ax, geo: _Geometry, edges: list[_Edge], rate_colour: dict[float, str]) -> None:
    """Signal lines (feedback dashed, in their lanes), arrow heads and size labels."""
    gap_count: dict[int, int] = {}
    gap_index: dict[int, int] = {}
    for i, e in enumerate(edges):
        if not e.feedback:
            g = geo.layer[e.dst]
            gap_index[i] = gap_count.get(g, 0)
            gap_count[g] = gap_index[i] + 1
    for i, e in enumerate(edges):
        colour = rate_colour[e.rate_hz]
        pts, lx, ly = _edge_path(geo, i, e, gap_index, gap_count)
        xs, ys = zip(*pts, strict=True)
        ax.add_line(Line2D(xs[:-1] + (xs[-1] - 0.12,), ys, color=colour, lw=1.1,
                           ls=(0, (4, 2)) if e.feedback else "-", zorder=1))
        ax.annotate("", xy=pts[-1], xytext=(pts[-1][0] - 0.15, pts[-1][1]), zorder=2,
                    arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 1.1, "shrinkA": 0, "shrinkB": 0})
        ax.text(lx, ly - 0.03, e.label, fontsize=6.5, ha="left", va="bottom", color=colour, zorder=4,
                bbox={"boxstyle": "round,pad=0.08", "fc": "white", "ec": "none", "alpha": 0.85})


def _draw_boxes(ax, geo: _Geometry) -> None:
    """Block boxes (stacked copies for a multiplicity), their titles and port names."""
    for k, n in geo.nodes.items():
        x, t, w, h = geo.box(k)
        fc = KIND_COLOURS.get(n.kind, "#ffffff")
        for s in range(min(n.multiplicity, 3) - 1, 0, -1):  # stacked copies
            ax.add_patch(FancyBboxPatch((x + 0.07 * s, t - 0.07 * s), w, h, boxstyle="round,pad=0.02",
                                        fc=fc, ec="0.3", lw=0.8, zorder=3))
        ax.add_patch(FancyBboxPatch((x, t), w, h, boxstyle="round,pad=0.02", fc=fc, ec="0.1",
                                    lw=1.0, ls="--" if n.kind == "subsystem" else "-", zorder=3))
        lines = [n.title] if n.kind == "subsystem" else [n.title, "" if n.title == n.kind else n.kind, n.info]
        ax.text(x + w / 2, t + h / 2, "\n".join(line for line in lines if line), ha="center", va="center",
                fontsize=7.5, zorder=5, linespacing=1.25)
        for side, plist in (("in", n.in_ports), ("out", n.out_ports)):
            if len(plist) < 2 or n.kind == "subsystem":
                continue
            for j, p in enumerate(plist):
                py = t + (j + 1) * h / (len(plist) + 1)
                px, ha = (x + 0.05, "left") if side == "in" else (x + w - 0.05, "right")
                ax.text(px, py, p, fontsize=5, ha=ha, va="center", color="0.3", zorder=5)


def _draw_legend(fig: Figure, nodes: dict[str, _Node], edges: list[_Edge], rates: list[float],
                 rate_colour: dict[float, str]) -> None:
    kinds = [k for k in KIND_COLOURS if any(n.kind == k for n in nodes.values())]
    handles = [Patch(fc=KIND_COLOURS[k], ec="0.2", label=k) for k in kinds]
    handles += [Line2D([], [], color=rate_colour[r], lw=1.5, label=_short_rate(r)) for r in rates]
    if any(e.feedback for e in edges):
        handles.append(Line2D([], [], color="0.3", lw=1.1, ls=(0, (4, 2)), label="feedback"))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 8), fontsize=7, frameon=False)


def draw_block_diagram(
    model: Model,
    path: str,
    *,
    title: str = "",
    collapse: bool = True,
    check: bool = True,
    dpi: int = 110,
    fmt: str | None = None,
) -> None:
    """Draw ``model`` as a layered block diagram and write it as SVG or PNG to ``path`` (atomically).

    Parameters
    ----------
    model : Model
        The block model.
    path : str or path-like
        Destination file (parent directories are created): SVG (scalable, the report pages' format) or PNG.
    title : str, optional
        Figure title.
    collapse : bool, optional
        Draw more than two structurally identical groups as the first one plus one summary box.
    check : bool, optional
        Run :meth:`Model.check` first (default) so that only consistent models are drawn.
    dpi : int, optional
        Resolution of a PNG [dots per inch] (an SVG is drawn in points, 72 per inch of the figure size).
    fmt : {"svg", "png"}, optional
        File format; default: from the suffix of ``path`` (``.svg`` -> SVG, anything else PNG). The SVG has a
        ``viewBox`` (it scales to any width), its glyphs as paths (no font dependence) and no date or random ids
        (the same model gives the same bytes).

    Raises
    ------
    WiringError
        ``check=True`` and the model has wiring problems, or the model has no block.
    ValueError
        ``fmt`` is neither ``"svg"`` nor ``"png"``.
    """
    fmt = (fmt or ("svg" if str(path).lower().endswith(".svg") else "png")).lower()
    if fmt not in ("svg", "png"):
        raise ValueError(f"fmt = {fmt!r}: expected 'svg' or 'png'")
    if check:
        model.check()
    if not model.blocks:
        raise WiringError(f"model {model.name!r} has no block to draw")
    nodes, edges, frames = _build_view(model, collapse)
    _mark_feedback(nodes, edges)
    layer = _layers(nodes, edges)
    geo = _geometry(nodes, edges, layer, title)
    width, height = geo.width, geo.height
    rates = sorted({e.rate_hz for e in edges}, reverse=True)
    rate_colour = {r: _RATE_COLOURS[i % len(_RATE_COLOURS)] for i, r in enumerate(rates)}

    legend_h = 0.9
    fig = Figure(figsize=(min(max(width, 6.0), 60.0), min(height + legend_h, 60.0)))
    ax = fig.add_axes((0.0, legend_h / (height + legend_h), 1.0, height / (height + legend_h)))
    ax.set_xlim(0, max(width, 6.0))
    ax.set_ylim(height, 0)
    ax.axis("off")
    if title:
        ax.text(_MARGIN, _MARGIN, title, fontsize=11, fontweight="bold", va="top")
    _draw_frames(ax, geo, frames)
    _draw_edges(ax, geo, edges, rate_colour)
    _draw_boxes(ax, geo)
    _draw_legend(fig, nodes, edges, rates, rate_colour)

    with atomic_path(path) as tmp:
        if fmt == "svg":
            with matplotlib.rc_context({"svg.hashsalt": "imod-block-diagram", "svg.fonttype": "path"}):
                fig.savefig(tmp, format="svg", metadata={"Date": None, "Creator": None})
        else:
            fig.savefig(tmp, format="png", dpi=dpi, metadata={"Software": None})
