"""Order of evaluation, algebraic loops and the Graphviz view of a system.

Two graphs matter. The component graph (an edge per connection) gives the
Gauss-Seidel order. The port graph adds, inside each FMU, an edge from an
input port to every output port that depends on it directly (the
ModelStructure's dependencies): a cycle there is an algebraic loop, values
that must agree at the same instant, which no order can satisfy.
"""

from __future__ import annotations

from .plan import Plan
from .system import ConfigError


def _port_graph(plan: Plan, links) -> dict[tuple[str, str], set[tuple[str, str]]]:
    edges: dict[tuple[str, str], set[tuple[str, str]]] = {}
    for link in links:
        su, du = plan.units[link.src_unit], plan.units[link.dst_unit]
        edges.setdefault((su.name, link.src_port), set()).add((du.name, link.dst_port))
    for u in plan.units:
        for out, ins in u.feedthrough.items():
            for i in ins:
                edges.setdefault((u.name, i), set()).add((u.name, out))
    return edges


def algebraic_loops(plan: Plan, links=None) -> list[list[tuple[str, str]]]:
    """Cycles of the port graph that pass through a direct feedthrough; each as a list of (comp, port)."""
    links = plan.links if links is None else links
    edges = _port_graph(plan, links)
    cycles = []
    for scc in _sccs(edges):
        if len(scc) > 1:
            cycles.append(_cycle_in(scc, edges))
    return cycles


def _sccs(edges):
    """Tarjan's strongly connected components (iterative)."""
    nodes = set(edges) | {n for targets in edges.values() for n in targets}
    index, low, on_stack, stack, out = {}, {}, set(), [], []
    counter = [0]
    for root in sorted(nodes):
        if root in index:
            continue
        work = [(root, iter(sorted(edges.get(root, ()))))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, it = work[-1]
            advanced = False
            for nxt in it:
                if nxt not in index:
                    index[nxt] = low[nxt] = counter[0]
                    counter[0] += 1
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(sorted(edges.get(nxt, ())))))
                    advanced = True
                    break
                if nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                comp = []
                while True:
                    n = stack.pop()
                    on_stack.discard(n)
                    comp.append(n)
                    if n == node:
                        break
                out.append(comp)
    return out


def _cycle_in(scc, edges):
    members = set(scc)
    start = min(scc)
    path, seen = [start], {start}
    node = start
    while True:
        nxt = sorted(n for n in edges.get(node, ()) if n in members)
        if start in nxt and len(path) > 1:
            return path
        candidates = [n for n in nxt if n not in seen] or nxt
        node = candidates[0]
        if node == start:
            return path
        path.append(node)
        seen.add(node)


def format_cycle(cycle) -> str:
    return " -> ".join(f"{c}.{p}" for c, p in cycle + cycle[:1])


def gauss_seidel_order(plan: Plan) -> list[int]:
    """Upstream components first; inside a cycle, an edge out of an output with no direct
    feedthrough is the one cut (its consumer then reads the previous step's value)."""
    system = plan.system
    names = [u.name for u in plan.units]
    if system.order is not None:
        missing = set(names) - set(system.order)
        unknown = set(system.order) - set(names)
        if missing or unknown or len(system.order) != len(names):
            raise ConfigError(system.settings_origin, f"order must list every component once; missing: "
                                                      f"{sorted(missing)}, unknown: {sorted(unknown)}")
        return [names.index(n) for n in system.order]
    n = len(plan.units)
    strong = [set() for _ in range(n)]  # edges through outputs that read their inputs directly
    weak = [set() for _ in range(n)]
    for link in plan.links:
        su = plan.units[link.src_unit]
        target = strong if su.feedthrough.get(link.src_port) else weak
        target[link.src_unit].add(link.dst_unit)
    # Kahn's algorithm on all edges; when stuck in a cycle, drop the weak edges of the earliest-declared
    # remaining component
    indeg = [0] * n
    edges = [strong[i] | weak[i] for i in range(n)]
    for i in range(n):
        for j in edges[i]:
            indeg[j] += 1
    order, done = [], [False] * n
    while len(order) < n:
        ready = [i for i in range(n) if not done[i] and indeg[i] == 0]
        if not ready:
            # cut the weak edges into the first remaining component that only weak edges block
            for j in range(n):
                if done[j]:
                    continue
                blockers = [i for i in range(n) if not done[i] and j in edges[i]]
                if all(j in weak[i] and j not in strong[i] for i in blockers):
                    for i in blockers:
                        edges[i].discard(j)
                        indeg[j] -= 1
                    break
            else:  # only strong edges left: an algebraic loop; order by declaration
                j = next(k for k in range(n) if not done[k])
                for i in range(n):
                    if not done[i] and j in edges[i]:
                        edges[i].discard(j)
                        indeg[j] -= 1
            continue
        i = ready[0]
        done[i] = True
        order.append(i)
        for j in edges[i]:
            indeg[j] -= 1
    return order


def to_dot(plan: Plan) -> str:
    """Graphviz: components as boxes, one edge per connection labelled with its ports."""
    lines = [f'digraph "{plan.system.name}" {{', "  rankdir=LR;", "  node [shape=box, style=rounded];"]
    for u in plan.units:
        lines.append(f'  "{u.name}" [label="{u.name}\\n{u.comp.path.name if u.comp.path else u.comp.fmu}"];')
    for link in plan.links:
        c = link.conn
        lines.append(f'  "{c.source.component}" -> "{c.target.component}" '
                     f'[label="{c.source.local} -> {c.target.local}"];')
    for e in plan.system.events:
        for c in e.plug:
            lines.append(f'  "{c.source.component}" -> "{c.target.component}" [style=dashed, '
                         f'label="plug when {e.when}"];')
    lines.append("}")
    return "\n".join(lines) + "\n"
