"""The stacked components of a plan: one vectorised expression per input y = x or φ(x).

:class:`_Run` holds the components that share one input, w = a‖y − c‖² + nᵀy − k, and
:class:`_Pairs` the pairs of one point dimension, w_q = s_q (‖y_F − y_S‖² − d_q²), with their
gradient rows (see :mod:`hnbf.core.barriers.plan`).
"""

from __future__ import annotations

import numpy as np

from hnbf._typing import FloatArray
from hnbf.core.barriers.leaves import (
    PairwiseSeparationBarrier,
)
from hnbf.core.barriers.mapped import MappedBarrier
from hnbf.core.barriers.plan_tree import IntArray, _Builder

DENSE_PAIR_ENTRIES = 4096
"""Pairs × state dimension up to which the flat pair kernel builds every pair's gradient row
(two flat scatters) and gathers the kept ones; above, it scatters the kept rows only."""


RunState = tuple[FloatArray | None, tuple[FloatArray, ...]]
"""What a run's values leave for its gradients: D = y − C (None: no disk), and each pair
group's differences y_F − y_S."""


class _Pairs:
    """The pairs of one point dimension p in a run: w_q = s_q (‖y_{F_q} − y_{S_q}‖² − d_q²).

    F, S are (Q, p) index arrays into y (the first and second point of every pair), gathered
    and subtracted in one expression, the expression of :class:`PairwiseSeparationBarrier`;
    ∇_y w_q is 2 s_q (y_F − y_S) in the columns F_q and its negative in S_q.
    """

    __slots__ = (
        "dense", "entries", "first", "flat_first", "flat_second", "local", "offsets", "position",
        "second", "signs", "uniform", "width",
    )  # fmt: skip

    def __init__(
        self, blocks: list[tuple[int, float, PairwiseSeparationBarrier]], size: int, width: int
    ) -> None:
        self.local = np.concatenate(
            [np.arange(start, start + len(leaf), dtype=np.intp) for start, _, leaf in blocks]
        )
        self.first = np.concatenate([leaf.pair_columns[0] for _, _, leaf in blocks])
        self.second = np.concatenate([leaf.pair_columns[1] for _, _, leaf in blocks])
        signs = np.concatenate([np.full(len(leaf), sign) for _, sign, leaf in blocks])
        self.signs = signs  # s_q = ±1, and the signed offsets s_q d_q² (d·d, never **)
        self.offsets = signs * np.concatenate([leaf.squared_distances for _, _, leaf in blocks])
        self.uniform = bool(np.all(signs == 1.0))
        self.position = np.full(size, -1, dtype=np.intp)  # run row -> pair q (−1: none)
        count = self.local.shape[0]
        self.position[self.local] = np.arange(count)
        # Every pair's gradient row in one flat (Q·width,) array: the entries of F and S.
        self.width = width  # the dimension of y
        rows = np.arange(count, dtype=np.intp)[:, None] * width
        self.flat_first = (rows + self.first).ravel()
        self.flat_second = (rows + self.second).ravel()
        self.entries = count * width
        self.dense = self.entries <= DENSE_PAIR_ENTRIES

    def every_gradient(self, delta: FloatArray, scale: float) -> FloatArray:
        """All Q gradient rows (Q, width): ``scale``·(y_F − y_S) in F, its negative in S."""
        gradients = np.zeros(self.entries)
        scaled = delta.ravel() * scale
        gradients[self.flat_first] = scaled
        gradients[self.flat_second] = -scaled
        return gradients.reshape(-1, self.width)

    def values(self, y: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The signed values w (Q,) and the differences y_F − y_S (Q, p) at y."""
        delta = y[self.first] - y[self.second]
        squared: FloatArray = np.add.reduce(delta * delta, axis=1)
        if not self.uniform:
            squared *= self.signs
        return squared - self.offsets, delta

    def scatter(self, gradients: FloatArray, delta: FloatArray, local: IntArray) -> None:
        """Write ∇_y w of the pairs among the rows ``local`` of ``gradients`` (zero there)."""
        which = self.position[local]
        rows = np.flatnonzero(which >= 0)
        if not rows.shape[0]:
            return
        q = which[rows]
        scaled = 2.0 * delta[q]
        if not self.uniform:
            scaled *= self.signs[q][:, None]
        gradients[rows[:, None], self.first[q]] = scaled
        gradients[rows[:, None], self.second[q]] = -scaled


class _Run:
    """The stacked components [start, stop) that share one input y: x, or p = φ(x).

    Their rows of w = a‖y − c‖² + nᵀy − k (zeros where a kind is absent, and for the user
    leaves and the pairs, whose values are set apart), with ∇_y w = 2a(y − c) + n, times
    J_φ(x) under a map; the pairs grouped by point dimension (:class:`_Pairs`).
    """

    __slots__ = (
        "centers", "coefficients", "linear", "mapped", "normals", "offsets", "pairs",
        "quadratic", "start", "stop", "unit",
    )  # fmt: skip

    def __init__(self, built: _Builder, start: int, stop: int, mapped: MappedBarrier | None):
        self.start, self.stop, self.mapped = start, stop, mapped
        p = built.dim if mapped is None else mapped.inner.dim
        size = stop - start
        self.coefficients, self.centers = np.zeros(size), np.zeros((size, p))
        self.normals, self.offsets = np.zeros((size, p)), np.zeros(size)
        quadratic = 0
        for first, a, block, block_offsets in built.quadratic:
            if start <= first < stop:
                rows = slice(first - start, first - start + block.shape[0])
                self.coefficients[rows], self.centers[rows] = a, block
                self.offsets[rows] = block_offsets
                quadratic += block.shape[0]
        linear = 0
        for i, normal, offset in built.linear:
            if start <= i < stop:
                self.normals[i - start], self.offsets[i - start] = normal, offset
                linear += 1
        self.quadratic, self.linear = quadratic > 0, linear > 0
        self.unit = quadratic == size and bool(np.all(self.coefficients == 1.0))
        groups: dict[int, list[tuple[int, float, PairwiseSeparationBarrier]]] = {}
        for first, sign, leaf in built.pairs:
            if start <= first < stop:
                groups.setdefault(leaf.point_dim, []).append((first - start, sign, leaf))
        self.pairs = tuple(_Pairs(blocks, size, p) for blocks in groups.values())

    def values(self, y: FloatArray) -> tuple[FloatArray, RunState]:
        """The signed values w (stop − start,) at y, and what the gradients need."""
        if self.quadratic:
            delta: FloatArray | None = y - self.centers
            assert delta is not None
            values: FloatArray = np.add.reduce(delta * delta, axis=1)
            if not self.unit:
                values *= self.coefficients
            if self.linear:
                values += self.normals @ y
            values -= self.offsets
        elif self.linear:
            values, delta = self.normals @ y - self.offsets, None
        else:
            values, delta = np.zeros(self.stop - self.start), None
        differences = []
        for group in self.pairs:
            part, difference = group.values(y)
            values[group.local] = part
            differences.append(difference)
        return values, (delta, tuple(differences))

    def gradients(self, state: RunState, local: IntArray) -> FloatArray:
        """∇_y w of the rows ``local`` (indices from ``start``), shape (k, p)."""
        delta, differences = state
        if delta is not None:
            if self.unit:
                gradients: FloatArray = 2.0 * delta[local]
            else:
                gradients = (2.0 * self.coefficients[local])[:, None] * delta[local]
            if self.linear:
                gradients += self.normals[local]
        elif self.linear:
            gradients = self.normals[local]
        else:
            gradients = np.zeros((local.shape[0], self.centers.shape[1]))
        for group, difference in zip(self.pairs, differences, strict=True):
            group.scatter(gradients, difference, local)
        return gradients
