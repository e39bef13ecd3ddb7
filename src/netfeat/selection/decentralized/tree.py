"""Team-wide sums and the budget's threshold over a spanning tree of the link graph.

A robot's part (:class:`TreeMember`, mixed into :class:`~netfeat.selection.decentralized.robot.Robot`):

1. **Tree.**  Every robot floods the pair ``(leader, depth)``, keeping the smallest leader id it
   hears (a BFS tree rooted at the lowest id of its connected component; the parent is the
   neighbour that gave it, ties to the lowest id).  A robot sends only when its pair changed; the
   phase ends when a round carries no message.  Then each robot tells its parent it is a child.
2. **Convergecast and broadcast.**  A robot sends its subtree's value to its parent once all its
   children have sent theirs; the root combines them and sends the result down the tree.  Used
   twice: for the sums ``(robots, sum p_f, sum t_f)`` (the shared score term, exact up to rounding),
   and for the ``k`` smallest ``(key_f / p_f, position)`` of the component, whose largest is the
   threshold below which the robots take their own candidates: exactly ``k`` picks in all.

Each message is sized by :func:`~netfeat.selection.decentralized.knowledge.payload_bytes`.
"""

from __future__ import annotations

from typing import Any, Callable, Iterable, Mapping

import numpy as np

__all__ = ["TreeMember", "merge_smallest", "hop_distances"]


def hop_distances(graph: Mapping[int, Iterable[int]], source: int, limit: int | None = None) -> dict[int, int]:
    """Hop distances from ``source`` in the link graph ``graph`` (robot -> its neighbours), breadth first,
    up to ``limit`` hops (None: all); robots not reached are absent.  A BFS tree's depths."""
    dist = {source: 0}
    frontier = [source]
    while frontier and (limit is None or dist[frontier[0]] < limit):
        nxt = []
        for a in frontier:
            for b in graph.get(a, ()):
                if b not in dist:
                    dist[b] = dist[a] + 1
                    nxt.append(b)
        frontier = nxt
    return dist


def merge_smallest(parts: list, budget: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``budget`` smallest ``(race, position)`` pairs of several ``(races, positions)`` lists
    (lexicographic), each position once (with its smallest race: two robots may claim one candidate)."""
    race = np.concatenate([p[0] for p in parts]) if parts else np.zeros(0)
    pos = np.concatenate([p[1] for p in parts]).astype(np.int32) if parts else np.zeros(0, np.int32)
    order = np.lexsort((pos, race))
    _, first = np.unique(pos[order], return_index=True)
    order = order[np.sort(first)][:budget]
    return race[order].copy(), pos[order].copy()


class TreeMember:
    """A robot's state and messages for the spanning tree (module docstring)."""

    id: int
    neighbours: tuple
    inbox: list
    outbox: dict

    def tree_start(self) -> None:
        """Start the tree phase as its own root: leader itself, depth 0, no parent, no children."""
        self.leader, self.depth, self.parent = self.id, 0, -1
        self.children: tuple = ()
        self._tree_changed = True

    # -- the tree ------------------------------------------------------------------------------
    def send_tree(self) -> None:
        """Tree round: send ``(leader, depth)`` to every neighbour, only if the pair changed."""
        msg = np.array([self.leader, self.depth], dtype=np.int32)
        self.outbox = {b: msg for b in self.neighbours} if self._tree_changed else {}
        self._tree_changed = False

    def read_tree(self) -> None:
        """Tree round: adopt the smallest ``(leader, depth + 1, sender)`` heard, if its leader is below its own id."""
        best = (self.leader, self.depth, self.parent)
        for b, msg in self.inbox:
            cand = (int(msg[0]), int(msg[1]) + 1, int(b))
            if cand < best and cand[0] < self.id:
                best = cand
        if best != (self.leader, self.depth, self.parent):
            self.leader, self.depth, self.parent = best
            self._tree_changed = True
        self.inbox = []

    def send_parent(self) -> None:
        """Tell the parent (if any) that this robot is its child."""
        self.outbox = {self.parent: "child"} if self.parent >= 0 else {}

    def read_parent(self) -> None:
        """Record the robots that said they are children, sorted."""
        self.children = tuple(sorted(int(b) for b, _ in self.inbox))
        self.inbox = []

    # -- one convergecast and broadcast --------------------------------------------------------
    def wave_start(self, own: Any, combine: Callable[[list], Any], finish: Callable[[Any], Any]) -> None:
        """Start a wave: ``own`` is this robot's value, ``combine`` merges a list of values, and the
        root applies ``finish`` to the component's value to get what it sends down.

        Parameters
        ----------
        own : object
            This robot's value.
        combine : callable
            Merges a list of values (its own and its children's subtree values) into one.
        finish : callable
            Applied by the root to the component's value; its result goes down the tree to
            every robot's ``result``.
        """
        self._parts = [own]
        self._pending = set(self.children)
        self._combine, self._finish = combine, finish
        self._sent_up = False
        self.result: Any = None
        self._send_down = False

    def send_wave(self) -> None:
        """Wave round: once every child has reported, send the subtree's value up (the root finishes
        it instead); a robot that received the result sends it on to its children."""
        self.outbox = {}
        if not self._sent_up and not self._pending:
            self._sent_up = True
            value = self._combine(self._parts)
            if self.parent >= 0:
                self.outbox = {self.parent: ("up", value)}
            else:
                self.result = self._finish(value)
                self._send_down = True
        if self._send_down:
            self._send_down = False
            self.outbox.update({c: ("down", self.result) for c in self.children})

    def read_wave(self) -> None:
        """Wave round: collect the children's subtree values, or the result coming down."""
        for b, (tag, value) in self.inbox:
            if tag == "up":
                self._parts.append(value)
                self._pending.discard(int(b))
            else:
                self.result = value
                self._send_down = True
        self.inbox = []
