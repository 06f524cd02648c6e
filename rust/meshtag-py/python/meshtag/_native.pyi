"""Typed stub of ``meshtag._native``, the pyo3 module behind the ``meshtag`` package."""

from typing import Literal, TypedDict, final

import numpy as np
import numpy.typing as npt

__version__: str

Mode = Literal["robust", "faithful"]
Chart = Literal["exp", "planar"]
Shape = Literal["square", "seed"]
Array32 = npt.NDArray[np.uint32]

class MeshError(ValueError):
    """A mesh or a tag request was rejected; the message names the problem."""

class TagStats(TypedDict):
    patch_faces: int
    patch_vertices: int
    rings: int
    safety_net_faces: int
    deferred: int
    swallowed_component: bool
    uv_conformal: bool
    uv_square: bool
    uv_flipped: int
    uv_moved: int
    uv_global: bool
    uv_circle: bool

@final
class Topology:
    """A validated polygon mesh with its vertex -> face adjacency.

    Immutable and safe to share across threads. Built in O(n) with the GIL released.
    Positions are float32 or float64 ``(N, 3)``; index arrays any integer dtype.
    """

    def __init__(
        self,
        positions: npt.ArrayLike,
        face_offsets: npt.ArrayLike,
        face_vertices: npt.ArrayLike,
    ) -> None:
        """Polygons as Blender stores them: face ``f`` is
        ``face_vertices[face_offsets[f]:face_offsets[f + 1]]``, counter-clockwise.

        Raises MeshError on a bad shape or dtype, an index out of range, bad offsets, a face
        with fewer than 3 vertices, a non-finite position, a coordinate beyond 1e60 in
        magnitude (``MAX_COORDINATE`` of the core: lengths to the fourth power stay finite in
        float64), a mesh whose bounding box spans less than 1e-30 (its largest side: below,
        they underflow, and float32 outputs lose their digits) or an empty mesh. What numpy
        cannot read as an array is a MeshError too.
        """

    @staticmethod
    def from_triangles(positions: npt.ArrayLike, triangles: npt.ArrayLike) -> Topology:
        """A triangle mesh given as ``(F, 3)`` vertex indices."""

    @property
    def num_faces(self) -> int: ...
    @property
    def num_vertices(self) -> int: ...
    def tag(
        self,
        face: int,
        levels: int,
        mode: Mode | None = "robust",
        chart: Chart | None = "exp",
        shape: Shape | None = "square",
        aspect: float | None = 1.0,
        angle: float | None = 0.0,
        step: Literal["seed", "local"] | float | None = None,
    ) -> Tag:
        """Tags the faces around ``face`` up to ``levels`` levels. O(region), GIL released.

        ``step`` is how far each level's box grows on every side: ``"seed"`` (default: the
        seed quad, the paper's), ``"local"`` (the median edge length within two rings of the
        seed), or a length in model units.

        ``None`` for an option is its default. ``face`` and ``levels`` are integers (``int``
        or anything with ``__index__``, such as ``numpy.int64``; not ``bool``), ``aspect``,
        ``angle`` and a step length real numbers (not ``bool``), the others strings.

        Raises MeshError for an argument of the wrong type, a face out of range (the message
        gives the valid range, ``0 to num_faces - 1``), negative levels or levels past 32
        bits, an unknown mode, chart, shape or step, ``aspect <= 0``, a non-finite ``angle``,
        a step length that is not finite and > 0, or a result that float32 cannot hold (an
        anchor point beyond 3.4e38) or that is not finite.
        """

@final
class Tag:
    """The result of one tag: faces grouped by level, each level in counter-clockwise order.

    Its arrays (``faces``, ``level_offsets``, ``anchor_*``, ``vertex*``, ``seed_*`` and the
    ``level(l)`` views of ``faces``) are read-only (``flags.writeable`` is False, and
    ``setflags(write=True)`` raises ``ValueError``: they are views of read-only arrays): copy
    one to change it. ``face_levels()`` and ``support()`` return new arrays on every call.
    """

    @property
    def seed_face(self) -> int: ...
    @property
    def faces(self) -> npt.NDArray[np.uint32]:
        """(k,) tagged faces, level 0 first, each level in its order."""
    @property
    def level_offsets(self) -> npt.NDArray[np.uint32]:
        """(levels_reached + 2,): level l is faces[level_offsets[l]:level_offsets[l + 1]]."""
    @property
    def levels_requested(self) -> int: ...
    @property
    def levels_reached(self) -> int:
        """The highest level that holds faces (<= levels_requested)."""
    @property
    def hit_boundary(self) -> bool:
        """A mesh border or the end of the connected component stopped growth."""
    @property
    def anchor_vertices(self) -> npt.NDArray[np.int64]:
        """(levels_reached + 1, 4) anchor vertex of each box corner, -1 where virtual."""
    @property
    def anchor_points(self) -> npt.NDArray[np.float32]:
        """(levels_reached + 1, 4, 3) anchor positions in space."""
    @property
    def anchor_chart(self) -> npt.NDArray[np.float64]:
        """(levels_reached + 1, 4, 2) anchor positions in the chart."""
    @property
    def vertices(self) -> npt.NDArray[np.uint32]:
        """(m,) vertices of tagged faces, increasing."""
    @property
    def vertex_levels(self) -> npt.NDArray[np.uint32]:
        """(m,) lowest level of each vertex's tagged faces."""
    @property
    def vertex_uv(self) -> npt.NDArray[np.float32]:
        """(m, 2) chart coordinates with B^levels_reached mapped onto the unit square."""
    @property
    def vertex_chart(self) -> npt.NDArray[np.float64]:
        """(m, 2) chart coordinates, seed centre at the origin."""
    @property
    def seed_center(self) -> npt.NDArray[np.float64]: ...
    @property
    def seed_normal(self) -> npt.NDArray[np.float64]: ...
    @property
    def stats(self) -> TagStats: ...
    def face_levels(self) -> npt.NDArray[np.uint32]:
        """(k,) the level of each entry of ``faces``."""
    def check(self) -> None:
        """Runs the core's invariant checker (disk, nesting, order of every region).

        Raises RuntimeError naming the broken promise (a bug in meshtag, not in the input).
        """
    def support(self) -> tuple[Array32, Array32, Array32, Array32]:
        """``(fans, fan_sizes, faces, points)``: what the tag read from the mesh.

        The vertices whose faces it listed (sorted) and how many faces each has, the faces
        whose vertex lists it read (sorted), and the vertices whose positions it read
        (sorted). On a mesh with the same vertex and face counts that agrees on these, the
        same call gives the same tag (the add-on checks an edited mesh against its cached
        topology this way, in O(region) instead of re-reading it).
        """
    def level(self, l: int) -> npt.NDArray[np.uint32]:  # noqa: E741
        """The faces of level ``l`` (a view into ``faces``); IndexError past levels_reached."""

def hard_scan(
    kind: Literal["head", "face"] = "head",
    seed: int = 0,
    faces: int = 20000,
    relief: float = 1.0,
    size_ratio: float = 50.0,
    cracks: int = 3,
    holes: int = 3,
    zero_area: int = 4,
    closed_parts: int = 2,
) -> tuple[npt.NDArray[np.float64], Array32, Array32]:
    """``(positions, offsets, corners)`` of a deterministic hard scan (meshtag::synth).

    float64 ``(n, 3)``, uint32 ``(f + 1,)``, uint32 ``(3 f,)``: all triangles, counter-clockwise
    seen from outside, ready for ``Topology(positions, offsets, corners)``. ``kind`` "head" is
    a closed ellipsoid with a sharp nose, "face" an open height field; ``faces`` the approximate
    surface face count; ``relief`` the largest normal displacement in mean edge lengths;
    ``size_ratio`` the largest over the smallest non-degenerate face area; then the numbers
    of cracks, holes, zero-area faces and small closed parts (eyes, teeth), which come last.
    Raises MeshError for an unknown kind, a negative relief or a size_ratio below 2.
    """

def _panic_for_test() -> None:
    """Panics inside Rust; the panic surfaces as RuntimeError. For the test suite only."""
