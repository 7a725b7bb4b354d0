"""Open tours from a fixed start over a distance matrix: nearest neighbour, 2-opt, Or-opt.

An order is a list of the nodes 1..n-1; the tour is 0 -> order[0] -> ... -> order[-1], with no
return. Every improvement step accepts only strictly shorter tours.
"""

import numpy as np


def open_tour_length(dist, order):
    """Return the length of the open path 0 -> order[0] -> order[1] -> ... (dist indices)."""
    nodes = [0] + [int(i) for i in order]
    return float(sum(dist[a, b] for a, b in zip(nodes, nodes[1:])))


def nearest_neighbour_order(dist):
    """Return the nodes 1..n-1 in nearest-neighbour order from node 0."""
    n = len(dist)
    left = set(range(1, n))
    order, here = [], 0
    while left:
        nxt = min(left, key=lambda j: (dist[here, j], j))
        order.append(nxt)
        left.remove(nxt)
        here = nxt
    return order


def two_opt(dist, order):
    """Return order improved by 2-opt on the open path from node 0 (never longer)."""
    path = [0] + list(order)
    n = len(path)
    improved = True
    while improved:
        improved = False
        for i in range(1, n - 1):
            a, b = path[i - 1], path[i]
            js = np.arange(i + 1, n)
            c = np.array(path)[js]
            nxt = np.array(path + [-1])[js + 1]
            tail = np.where(nxt >= 0, dist[c, np.maximum(nxt, 0)], 0.0)
            new_tail = np.where(nxt >= 0, dist[b, np.maximum(nxt, 0)], 0.0)
            delta = dist[a, c] + new_tail - dist[a, b] - tail
            k = int(np.argmin(delta))
            if delta[k] < -1e-9:
                j = int(js[k])
                path[i:j + 1] = path[i:j + 1][::-1]
                improved = True
    return path[1:]


def or_opt(dist, order, max_segment=3):
    """Return order improved by moving segments of up to max_segment nodes (never longer)."""
    path = [0] + list(order)
    improved = True
    while improved:
        improved = False
        for seg in range(1, max_segment + 1):
            for i in range(1, len(path) - seg + 1):
                first, last = path[i], path[i + seg - 1]
                prev = path[i - 1]
                after = path[i + seg] if i + seg < len(path) else None
                gain = dist[prev, first] + (0.0 if after is None else
                                            dist[last, after] - dist[prev, after])
                rest = path[:i] + path[i + seg:]
                q0 = np.array(rest)
                q1 = np.array(rest[1:] + [-1])
                has_next = q1 >= 0
                q1c = np.maximum(q1, 0)
                best = None
                for flip in (False, True):
                    a, b = (last, first) if flip else (first, last)
                    cost = dist[q0, a] + np.where(has_next, dist[b, q1c] - dist[q0, q1c], 0.0)
                    if not flip:
                        cost[i - 1] = np.inf        # the segment's own place
                    j = int(np.argmin(cost))
                    if cost[j] < gain - 1e-9 and (best is None or cost[j] < best[0]):
                        best = (cost[j], j, flip)
                if best is not None:
                    _, j, flip = best
                    segment = path[i:i + seg][::-1] if flip else path[i:i + seg]
                    path = rest[:j + 1] + segment + rest[j + 1:]
                    improved = True
                    break
            if improved:
                break
    return path[1:]


def improve_order(dist, order):
    """Return order after 2-opt and Or-opt rounds (never longer than order)."""
    better = two_opt(dist, order)
    for _ in range(5):
        length = open_tour_length(dist, better)
        better = two_opt(dist, or_opt(dist, better))
        if open_tour_length(dist, better) >= length - 1e-9:
            break
    return better
