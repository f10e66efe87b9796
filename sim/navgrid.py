"""Navigation grid: which cells the agent can stand on, and geodesic distance.

Cells are ``cell`` metres square; cell (i, j) has its centre at
((i + 0.5) cell, (j + 0.5) cell). Two occupancy layers are kept: the static
one (walls and furniture, fixed for a scene) and the cells blocked by each
movable object, which the world updates after every push for each object that
moved. Distance fields are cached per target and layer and dropped whenever
the occupancy changes, so a query after a push never sees the old layout.

The agent moves 0.25 m along x or y only (yaw is a multiple of 90 degrees)
and a move succeeds when the destination cell is free, so geodesic distance is
a 4-connected breadth-first search over free cells.
"""

from __future__ import annotations

import numpy as np


class NavGrid:
    def __init__(self, static_free: np.ndarray, cell: float):
        self.static_free = static_free.astype(bool)
        self.cell = cell
        self.shape = self.static_free.shape
        self._object_cells: dict[int, np.ndarray] = {}
        self._blocked_count = np.zeros(self.shape, dtype=np.int32)
        self._fields: dict[tuple, np.ndarray] = {}

    # ---------------------------------------------------------- cells ----
    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        return int(np.floor(x / self.cell)), int(np.floor(y / self.cell))

    def center(self, i: int, j: int) -> tuple[float, float]:
        return (i + 0.5) * self.cell, (j + 0.5) * self.cell

    def in_bounds(self, i: int, j: int) -> bool:
        return 0 <= i < self.shape[0] and 0 <= j < self.shape[1]

    def free(self, with_movables: bool = True) -> np.ndarray:
        """Boolean (nx, ny) map of cells the agent can stand on."""
        if not with_movables:
            return self.static_free
        return self.static_free & (self._blocked_count == 0)

    def is_free(self, i: int, j: int, with_movables: bool = True) -> bool:
        if not self.in_bounds(i, j) or not self.static_free[i, j]:
            return False
        return not with_movables or self._blocked_count[i, j] == 0

    # -------------------------------------------------------- objects ----
    def set_object_cells(self, object_id: int, cells: np.ndarray) -> None:
        """Replace the cells (k, 2) blocked by one movable object."""
        old = self._object_cells.get(object_id)
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        if old is not None and np.array_equal(old, cells):
            return
        if old is not None and len(old):
            np.subtract.at(self._blocked_count, (old[:, 0], old[:, 1]), 1)
        if len(cells):
            np.add.at(self._blocked_count, (cells[:, 0], cells[:, 1]), 1)
        self._object_cells[object_id] = cells
        self._drop_movable_fields()

    def _drop_movable_fields(self) -> None:
        # static-layer fields stay valid: only the movable layer changed
        for key in [k for k in self._fields if k[1]]:
            del self._fields[key]

    def object_cells(self, object_id: int) -> np.ndarray:
        return self._object_cells.get(object_id, np.zeros((0, 2), dtype=np.int64))

    def clear_objects(self) -> None:
        self._object_cells.clear()
        self._blocked_count[:] = 0
        self._drop_movable_fields()

    # ------------------------------------------------------ distances ----
    def distance_field(self, target: tuple[int, int], with_movables: bool = False) -> np.ndarray:
        """Geodesic distance (metres) from every cell to ``target``; inf where unreachable."""
        key = (tuple(target), with_movables)
        if key not in self._fields:
            self._fields[key] = self._bfs(target, self.free(with_movables))
        return self._fields[key]

    def _bfs(self, target, free) -> np.ndarray:
        dist = np.full(self.shape, np.inf)
        if not self.in_bounds(*target) or not free[target]:
            return dist
        frontier = np.zeros(self.shape, dtype=bool)
        frontier[target] = True
        reached = frontier.copy()
        steps = 0
        while frontier.any():
            dist[frontier] = steps * self.cell
            grown = np.zeros_like(frontier)
            grown[1:] |= frontier[:-1]
            grown[:-1] |= frontier[1:]
            grown[:, 1:] |= frontier[:, :-1]
            grown[:, :-1] |= frontier[:, 1:]
            frontier = grown & free & ~reached
            reached |= frontier
            steps += 1
        return dist

    def geodesic(self, start: tuple[float, float], goal: tuple[float, float], with_movables: bool = False) -> float:
        """Geodesic distance in metres between the cells holding two points."""
        field = self.distance_field(self.cell_of(*goal), with_movables)
        i, j = self.cell_of(*start)
        return float(field[i, j]) if self.in_bounds(i, j) else float("inf")

    def path(self, start: tuple[float, float], goal: tuple[float, float], with_movables: bool = False) -> list:
        """Cells (i, j) of one shortest path from start to goal, or [] when there is none."""
        field = self.distance_field(self.cell_of(*goal), with_movables)
        cell = self.cell_of(*start)
        if not self.in_bounds(*cell) or not np.isfinite(field[cell]):
            return []
        cells = [cell]
        while field[cell] > 0:
            i, j = cell
            cell = min(((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)), key=lambda c: self._at(field, c))
            cells.append(cell)
        return cells

    def _at(self, field: np.ndarray, cell) -> float:
        return float(field[cell]) if self.in_bounds(*cell) else float("inf")

    def nearest_free_cell(self, x: float, y: float, with_movables: bool = False) -> tuple[int, int] | None:
        """The free cell whose centre is closest to (x, y)."""
        free = np.argwhere(self.free(with_movables))
        if not len(free):
            return None
        d = np.linalg.norm((free + 0.5) * self.cell - (x, y), axis=1)
        return tuple(int(v) for v in free[int(np.argmin(d))])

    def reachable(self, start: tuple[float, float], goal: tuple[float, float]) -> bool:
        """Whether a path exists with the movable objects where they are now."""
        return np.isfinite(self.geodesic(start, goal, with_movables=True))

    def reachable_without(self, start: tuple[float, float], goal: tuple[float, float], object_ids) -> bool:
        """Whether a path would exist if these movable objects were gone (the others where they are)."""
        blocked = self._blocked_count.copy()
        for oid in object_ids:
            cells = self.object_cells(oid)
            if len(cells):
                np.subtract.at(blocked, (cells[:, 0], cells[:, 1]), 1)
        field = self._bfs(self.cell_of(*goal), self.static_free & (blocked == 0))
        i, j = self.cell_of(*start)
        return self.in_bounds(i, j) and bool(np.isfinite(field[i, j]))
