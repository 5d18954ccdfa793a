"""The liquid's free surface as a triangle mesh, reconstructed from its particles by splashsurf.

A viewer shows a liquid as water rather than as dots when it has a surface to render. :class:`SurfaceReconstruction`
extracts one from the fluid's particle positions with ``pysplashsurf``, the Python bindings of splashsurf (Löschner,
Böttcher, Jeske and Bender 2023, "Weighted Laplacian smoothing for surface reconstruction of particle-based
fluids", Proc. Vision, Modeling, and Visualization (VMV)), an optional dependency
(``pip install 'wsph[surface]'``). The method, as that paper and splashsurf's documentation give it:

1. each particle's density by an SPH sum with a cubic spline kernel of compact support ``2 l`` (``l`` the smoothing
   length);
2. the colour field ``c(x) = sum_j (m_j / rho_j) W(x - x_j, 2 l)`` (about 1 inside the liquid, 0 outside) on a
   sparse grid of marching cubes of edge ``cube_size``;
3. the iso-surface ``c = iso`` by marching cubes (Lorensen and Cline 1987, "Marching cubes: a high resolution 3D
   surface construction algorithm", Computer Graphics 21(4), 163-169): a closed, outward-oriented triangle mesh
   around the particles given (walls are not given, so it closes around the liquid at a wall too);
4. optionally, the paper's weighted Laplacian smoothing of the vertices (each vertex's weight from the number of
   particles near it, so that thin sheets and single particles are smoothed more than the bulk's surface) and
   smoothed vertex normals.

``l``, ``cube_size`` and the radius ``r`` enter only as lengths: the particle volume splashsurf computes from ``r``
cancels in ``m_j / rho_j``, so ``r`` sets the length scale of the two others (both are given in multiples of it,
as splashsurf's command line takes them).

Reproducibility: the same particles give the same surface to round-off, not bit for bit (the normals' last bits,
1e-7, and at times the order of the vertices differ from one call to the next), so a restarted run's surface
equals the uninterrupted run's to round-off while its particles are equal bit for bit.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["SurfaceReconstruction", "Surface", "as_reconstruction", "require_pysplashsurf", "enclosed_volume",
           "MISSING"]

MISSING = "--surface needs pysplashsurf: pip install 'wsph[surface]'"


def require_pysplashsurf():
    """The ``pysplashsurf`` module, or an ImportError that says how to install it (:data:`MISSING`)."""
    try:
        import pysplashsurf
    except ImportError as exc:
        raise ImportError(MISSING) from exc
    return pysplashsurf


@dataclasses.dataclass(frozen=True)
class Surface:
    """One frame's surface mesh.

    Attributes:
        vertices: (k, 3) float32 vertex positions [m].
        triangles: (f, 3) int32 vertex indices of each triangle, counter-clockwise seen from outside (outward
            normals by the right-hand rule, USD's default ``rightHanded`` orientation).
        normals: (k, 3) float32 unit vertex normals [-], pointing out of the liquid, or None.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray | None = None


@dataclasses.dataclass(frozen=True)
class SurfaceReconstruction:
    """Parameters of splashsurf's reconstruction (module docstring) and the reconstruction itself: call it on a
    frame's fluid positions.

    The defaults are the values of splashsurf's own example (``splashsurf reconstruct ... -r=0.025 -l=2.0 -c=0.5
    -t=0.6 --mesh-smoothing-weights=on --mesh-smoothing-iters=15 --normals=on --normals-smoothing-iters=10``, in
    pysplashsurf's README; 0.6 is also pysplashsurf's default threshold); what a run takes for ``particle_radius``
    is half its particle spacing (:class:`wsph.frames.StageWriter`).

    Args:
        particle_radius: the particle radius ``r`` [m], > 0; None: set from the run (half the spacing).
        smoothing_length: the SPH smoothing length ``l`` in multiples of ``r`` [-], > 0 (compact support ``2 l``).
        cube_size: the marching cubes' edge length in multiples of ``r`` [-], > 0 (finer is smoother and costs more).
        iso: the colour field's value at the surface [-], in (0, 1).
        smoothing_iters: iterations of the weighted Laplacian smoothing of the vertices (>= 0; 0: none).
        normals: compute vertex normals (smoothed over ``normals_smoothing_iters`` iterations, >= 0).
    """

    particle_radius: float | None = None
    smoothing_length: float = 2.0
    cube_size: float = 0.5
    iso: float = 0.6
    smoothing_iters: int = 15
    normals: bool = True
    normals_smoothing_iters: int = 10

    def __post_init__(self):
        r = self.particle_radius
        if r is not None and not (np.isfinite(r) and r > 0.0):
            raise ValueError(f"particle_radius must be None or a positive length [m], got {r!r}")
        for name in ("smoothing_length", "cube_size"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive (in multiples of the particle radius), got {value!r}")
        if not 0.0 < self.iso < 1.0:
            raise ValueError(f"iso must be in (0, 1) (the colour field at the surface), got {self.iso!r}")
        for name in ("smoothing_iters", "normals_smoothing_iters"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {value!r}")

    def parameters(self) -> dict:
        """The parameters as a dict (for the stage's metadata)."""
        return dataclasses.asdict(self)

    def __call__(self, positions) -> Surface:
        """The surface around ``positions`` ((n, 3) [m], the fluid's particles only); an empty mesh where n is 0.

        Raises ImportError (:data:`MISSING`) where pysplashsurf is not installed, ValueError where
        ``particle_radius`` is None.
        """
        splashsurf = require_pysplashsurf()
        if self.particle_radius is None:
            raise ValueError("particle_radius is None: give it, or let the StageWriter set it from the run")
        x = np.ascontiguousarray(np.asarray(positions, dtype=np.float32))
        if x.ndim != 2 or x.shape[1] != 3:
            raise ValueError(f"positions must have shape (n, 3), got {x.shape}")
        if not len(x):
            return Surface(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32),
                           np.zeros((0, 3), np.float32) if self.normals else None)
        mesh, _ = splashsurf.reconstruction_pipeline(
            x, particle_radius=float(self.particle_radius), smoothing_length=float(self.smoothing_length),
            cube_size=float(self.cube_size), iso_surface_threshold=float(self.iso),
            mesh_smoothing_weights=True, mesh_smoothing_iters=int(self.smoothing_iters) or None,
            compute_normals=self.normals, normals_smoothing_iters=int(self.normals_smoothing_iters) or None)
        vertices = np.ascontiguousarray(mesh.mesh.vertices, dtype=np.float32)
        triangles = np.ascontiguousarray(mesh.mesh.triangles, dtype=np.int32)
        normals = None
        if self.normals:
            normals = np.ascontiguousarray(mesh.point_attributes["normals"], dtype=np.float32)
        return Surface(vertices, triangles, normals)


def as_reconstruction(surface, dim: int, rho0: float) -> SurfaceReconstruction | None:
    """A run's ``surface`` option checked for a scene of ``dim`` dimensions whose equation of state has the rest
    density ``rho0`` [kg/m^3]: None or False gives None, True the defaults, a :class:`SurfaceReconstruction`
    itself. ValueError for anything else, a scene that is not 3-D or a gas (``rho0`` 0: no free surface);
    ImportError (:data:`MISSING`) where pysplashsurf is not installed."""
    if surface is None or surface is False:
        return None
    if surface is True:
        surface = SurfaceReconstruction()
    if not isinstance(surface, SurfaceReconstruction):
        raise ValueError(f"surface must be None, True or a wsph.surface.SurfaceReconstruction, got {surface!r}")
    if dim != 3:
        raise ValueError(f"surface: a surface mesh needs a 3-D scene, this one is {dim}-D (its particles have no "
                         "surface mesh to render)")
    if not rho0 > 0.0:
        raise ValueError("surface: a free surface is a liquid's, and this scene's fluid is a gas (no rest density)")
    require_pysplashsurf()
    return surface


def enclosed_volume(vertices, triangles) -> float:
    """The volume [m^3] a closed, outward-oriented triangle mesh encloses, by the divergence theorem:
    ``V = (1/6) sum_f x_a . (x_b x x_c)`` over its triangles ``(a, b, c)`` (the signed volumes of the tetrahedra
    from the origin; float64)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(triangles, dtype=np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)
