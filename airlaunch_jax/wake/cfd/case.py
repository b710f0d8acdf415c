"""The carrier wake case: free stream, mesh settings and every OpenFOAM file of one run.

Half model (symmetry plane y = 0) in carrier axes, box domain, all outer faces one
`farfield` patch whose free-stream conditions let the air in or out by the local flux
(so one patch set serves every pitch angle); the free stream is
U = V (-cos a, 0, sin a). Mesh: a blockMesh background box, refined by snappyHexMesh in
nested boxes around the hold and the wake and at the carrier's three closed surfaces
(`geometry.py`). Solver: simpleFoam (steady, incompressible) with k-omega SST (Menter
1994) and wall functions; why incompressible at Mach 0.7 is argued in docs/physics.md.
"""
import dataclasses
import math
import os
from dataclasses import dataclass, field

from . import foam
from .foam import Named, Raw, Vector
from .geometry import CarrierGeometry, stl_text, surfaces, validate_geometry

LIBS_FIELD = Raw('("libfieldFunctionObjects.so")')


def _param(default, lo, hi, source):
    return field(default=default, metadata=dict(range=(lo, hi), source=source))


@dataclass(frozen=True)
class FreeStream:
    """Flight condition: ISA 10 km, the source paper's 210 m/s."""
    speed_mps: float = _param(210.0, 10.0, 320.0, "paper section 3")
    density_kgpm3: float = _param(0.4135, 0.01, 1.5, "ISA (U.S. Standard Atmosphere 1976) at 10 km")
    temperature_k: float = _param(223.25, 150.0, 320.0, "ISA at 10 km")
    viscosity_pas: float = _param(1.458e-5, 1e-6, 1e-4, "Sutherland's law at 223.25 K (ISA)")
    turbulence_intensity: float = _param(0.001, 0.0, 0.05, "[est] calm air at altitude")
    viscosity_ratio: float = _param(1.0, 0.01, 100.0, "[est] free-stream nu_t / nu")

    @property
    def nu_m2ps(self):
        return self.viscosity_pas / self.density_kgpm3

    @property
    def mach(self):
        return self.speed_mps / math.sqrt(1.4 * 287.05287 * self.temperature_k)

    def velocity(self, pitch_deg):
        """Free stream in carrier axes at carrier pitch a: V (-cos a, 0, sin a)."""
        a = math.radians(pitch_deg)
        return (-self.speed_mps * math.cos(a), 0.0, self.speed_mps * math.sin(a))

    @property
    def k_m2ps2(self):
        return 1.5 * (self.turbulence_intensity * self.speed_mps) ** 2

    @property
    def omega_1ps(self):
        return self.k_m2ps2 / (self.viscosity_ratio * self.nu_m2ps)


@dataclass(frozen=True)
class MeshSettings:
    """Background cell size and the snappyHexMesh refinement levels (level L: size / 2^L)."""
    name: str = "production"
    background_cell_m: float = 8.0
    domain_min_m: tuple = (-160.0, 0.0, -104.0)
    domain_max_m: tuple = (120.0, 88.0, 88.0)
    # (level, (x0, y0, z0), (x1, y1, z1)) boxes, coarse to fine
    boxes: tuple = ((2, (-64.0, 0.0, -44.0), (32.0, 12.0, 12.0)),
                    (3, (-36.0, 0.0, -24.0), (30.0, 7.0, 9.0)),
                    (4, (-12.0, 0.0, -3.0), (28.0, 4.5, 7.0)))
    surface_levels: tuple = (("hold", 5), ("forward", 4), ("tail", 5))
    location_in_mesh_m: tuple = (-101.3, 41.7, 51.1)

    def scaled(self, name, factor):
        """The same nesting with every cell `factor` times larger (factor < 1: finer)."""
        return dataclasses.replace(self, name=name, background_cell_m=self.background_cell_m * factor)


MESHES = {"production": MeshSettings()}
MESHES["coarse"] = MESHES["production"].scaled("coarse", 1.5)
MESHES["fine"] = MESHES["production"].scaled("fine", 1.0 / 1.5)
MESHES["finest"] = MESHES["production"].scaled("finest", 1.0 / 2.25)   # the fine mesh's own check


def mesh_settings(mesh):
    if isinstance(mesh, MeshSettings):
        return mesh
    if mesh not in MESHES:
        raise ValueError(f"mesh = {mesh!r}: allowed values are {sorted(MESHES)} or a MeshSettings")
    return MESHES[mesh]


def check_pitch(pitch_deg):
    if not (isinstance(pitch_deg, (int, float)) and math.isfinite(pitch_deg) and -5.0 <= pitch_deg <= 15.0):
        raise ValueError(f"pitch_deg = {pitch_deg!r} is outside its allowed range [-5, 15] deg")
    return float(pitch_deg)


def validate_free_stream(fs):
    for f in dataclasses.fields(fs):
        v = getattr(fs, f.name)
        lo, hi = f.metadata["range"]
        if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
            raise ValueError(f"FreeStream.{f.name} = {v!r} is outside its allowed range [{lo:g}, {hi:g}]")
    return fs


# ---- mesh dictionaries -----------------------------------------------------------------------

def block_mesh_dict(mesh):
    lo, hi = mesh.domain_min_m, mesh.domain_max_m
    n = [max(1, int(round((b - a) / mesh.background_cell_m))) for a, b in zip(lo, hi)]
    v = [Vector((x, y, z)) for z in (lo[2], hi[2]) for y in (lo[1], hi[1]) for x in (lo[0], hi[0])]
    # vertex k = ix + 2 iy + 4 iz
    faces = {"xmin": "(0 4 6 2)", "xmax": "(1 3 7 5)", "ymin": "(0 1 5 4)", "ymax": "(2 6 7 3)",
             "zmin": "(0 2 3 1)", "zmax": "(4 5 7 6)"}
    boundary = [
        Named(("farfield", {"type": "patch", "faces": [Raw(faces[k]) for k in
                                                        ("xmin", "xmax", "ymax", "zmin", "zmax")]})),
        Named(("symmetry", {"type": "symmetry", "faces": [Raw(faces["ymin"])]})),
    ]
    return {"scale": 1, "vertices": v,
            "blocks": [Raw(f"hex (0 1 3 2 4 5 7 6) ({n[0]} {n[1]} {n[2]}) simpleGrading (1 1 1)")],
            "edges": [], "boundary": boundary, "mergePatchPairs": []}, n


SURFACE_NAMES = ("hold", "forward", "tail")
WALLS = '"(hold|forward|tail).*"'


def snappy_dict(mesh):
    geometry = {f"{s}.stl": {"type": "triSurfaceMesh", "name": s} for s in SURFACE_NAMES}
    for k, (level, a, b) in enumerate(mesh.boxes):
        geometry[f"box{k}"] = {"type": "searchableBox", "min": Vector(a), "max": Vector(b)}
    levels = dict(mesh.surface_levels)
    castellated = {
        "maxLocalCells": 2000000, "maxGlobalCells": 4000000, "minRefinementCells": 0,
        "maxLoadUnbalance": 0.2, "nCellsBetweenLevels": 2,
        "features": [],
        "refinementSurfaces": {s: {"level": Vector((levels[s], levels[s])), "patchInfo": {"type": "wall"}}
                               for s in SURFACE_NAMES},
        "resolveFeatureAngle": 30,
        "refinementRegions": {f"box{k}": {"mode": "inside", "levels": [Vector((1e15, level))]}
                              for k, (level, a, b) in enumerate(mesh.boxes)},
        "locationInMesh": Vector(mesh.location_in_mesh_m),
        "allowFreeStandingZoneFaces": "true",
    }
    snap = {"nSmoothPatch": 3, "tolerance": 2.0, "nSolveIter": 50, "nRelaxIter": 5,
            "nFeatureSnapIter": 10, "implicitFeatureSnap": "true", "explicitFeatureSnap": "false",
            "multiRegionFeatureSnap": "false"}
    layers = {"relativeSizes": "true", "layers": {}, "expansionRatio": 1.2, "finalLayerThickness": 0.5,
              "minThickness": 0.1, "nGrow": 0, "featureAngle": 60, "nRelaxIter": 3,
              "nSmoothSurfaceNormals": 1, "nSmoothNormals": 3, "nSmoothThickness": 10,
              "maxFaceThicknessRatio": 0.5, "maxThicknessToMedialRatio": 0.3,
              "minMedialAxisAngle": 90, "nBufferCellsNoExtrude": 0, "nLayerIter": 50}
    quality = {"maxNonOrtho": 65, "maxBoundarySkewness": 20, "maxInternalSkewness": 4,
               "maxConcave": 80, "minVol": 1e-13, "minTetQuality": 1e-15, "minArea": -1,
               "minTwist": 0.02, "minDeterminant": 0.001, "minFaceWeight": 0.05,
               "minVolRatio": 0.01, "minTriangleTwist": -1, "nSmoothScale": 4,
               "errorReduction": 0.75, "relaxed": {"maxNonOrtho": 75}}
    return {"castellatedMesh": "true", "snap": "true", "addLayers": "false",
            "geometry": geometry, "castellatedMeshControls": castellated, "snapControls": snap,
            "addLayersControls": layers, "meshQualityControls": quality, "mergeTolerance": 1e-6}


# ---- solver dictionaries ---------------------------------------------------------------------

def _vec(u):
    return f"({u[0]:.10g} {u[1]:.10g} {u[2]:.10g})"


def field_files(fs, pitch_deg):
    u = _vec(fs.velocity(pitch_deg))
    k, om = f"{fs.k_m2ps2:.8g}", f"{fs.omega_1ps:.8g}"
    sym = {"symmetry": {"type": "symmetry"}}

    def f(name, cls, dims, internal, far, wall):
        return foam.dictionary_text({"dimensions": Raw(dims), "internalField": Raw(internal),
                                     "boundaryField": {"farfield": far, WALLS: wall, **sym}},
                                    cls=cls, obj=name)
    return {
        "U": f("U", "volVectorField", "[0 1 -1 0 0 0 0]", f"uniform {u}",
               {"type": "freestreamVelocity", "freestreamValue": Raw(f"uniform {u}"),
                "value": Raw(f"uniform {u}")},
               {"type": "noSlip"}),
        "p": f("p", "volScalarField", "[0 2 -2 0 0 0 0]", "uniform 0",
               {"type": "freestreamPressure", "freestreamValue": Raw("uniform 0"),
                "supersonic": "false", "value": Raw("uniform 0")},
               {"type": "zeroGradient"}),
        "k": f("k", "volScalarField", "[0 2 -2 0 0 0 0]", f"uniform {k}",
               {"type": "inletOutlet", "inletValue": Raw(f"uniform {k}"), "value": Raw(f"uniform {k}")},
               {"type": "kqRWallFunction", "value": Raw(f"uniform {k}")}),
        "omega": f("omega", "volScalarField", "[0 0 -1 0 0 0 0]", f"uniform {om}",
                   {"type": "inletOutlet", "inletValue": Raw(f"uniform {om}"), "value": Raw(f"uniform {om}")},
                   {"type": "omegaWallFunction", "value": Raw(f"uniform {om}")}),
        "nut": f("nut", "volScalarField", "[0 2 -1 0 0 0 0]", "uniform 0",
                 {"type": "calculated", "value": Raw("uniform 0")},
                 {"type": "nutkWallFunction", "value": Raw("uniform 0")}),
    }


def control_dict(n_iter, application="simpleFoam"):
    return {"application": application, "startFrom": "latestTime", "startTime": 0,
            "stopAt": "endTime", "endTime": n_iter, "deltaT": 1, "writeControl": "timeStep",
            "writeInterval": n_iter, "purgeWrite": 1, "writeFormat": "ascii", "writePrecision": 7,
            "writeCompression": "off", "timeFormat": "general", "timePrecision": 6,
            "runTimeModifiable": "true"}


def fv_schemes():
    return {
        "ddtSchemes": {"default": "steadyState"},
        "gradSchemes": {"default": Raw("cellLimited Gauss linear 1")},
        "divSchemes": {"default": "none",
                       "div(phi,U)": Raw("bounded Gauss linearUpwind grad(U)"),
                       "div(phi,k)": Raw("bounded Gauss upwind"),
                       "div(phi,omega)": Raw("bounded Gauss upwind"),
                       "div((nuEff*dev2(T(grad(U)))))": Raw("Gauss linear")},
        "laplacianSchemes": {"default": Raw("Gauss linear limited corrected 0.33")},
        "interpolationSchemes": {"default": "linear"},
        "snGradSchemes": {"default": Raw("limited corrected 0.33")},
        "wallDist": {"method": "meshWave"},
    }


def fv_solution():
    return {
        "solvers": {
            "p": {"solver": "GAMG", "smoother": "GaussSeidel", "tolerance": 1e-7, "relTol": 0.1},
            '"(U|k|omega)"': {"solver": "smoothSolver", "smoother": "symGaussSeidel",
                              "tolerance": 1e-8, "relTol": 0.1},
        },
        "SIMPLE": {"nNonOrthogonalCorrectors": 0, "consistent": "yes",
                   "residualControl": {"p": 1e-4, "U": 1e-5, '"(k|omega)"': 1e-5}},
        "relaxationFactors": {"equations": {"U": 0.7, '".*"': 0.6}},
        "potentialFlow": {"nNonOrthogonalCorrectors": 3},
    }


def sample_dict(points):
    body = "\n".join(f"            ({x:.4f} {y:.4f} {z:.4f})" for x, y, z in points)
    return {"type": "sets", "libs": Raw('("libsampling.so")'), "writeControl": "writeTime",
            "interpolationScheme": "cellPoint", "setFormat": "raw", "fields": Raw("(U k)"),
            "sets": [Named(("wake", {"type": "cloud", "axis": "xyz",
                                     "points": Raw("\n        (\n" + body + "\n        )")}))]}


def write_mesh_case(case, geometry=None, mesh="production", n_procs=2):
    """Folder with the background mesh, the STL surfaces and snappyHexMesh's dictionary."""
    g = validate_geometry(geometry or CarrierGeometry())
    m = mesh_settings(mesh)
    for sub in ("system", "constant/triSurface"):
        os.makedirs(os.path.join(case, sub), exist_ok=True)
    bmd, n = block_mesh_dict(m)
    files = {"system/blockMeshDict": foam.dictionary_text(bmd, obj="blockMeshDict"),
             "system/snappyHexMeshDict": foam.dictionary_text(snappy_dict(m), obj="snappyHexMeshDict"),
             "system/controlDict": foam.dictionary_text(control_dict(1), obj="controlDict"),
             "system/fvSchemes": foam.dictionary_text(fv_schemes(), obj="fvSchemes"),
             "system/fvSolution": foam.dictionary_text(fv_solution(), obj="fvSolution"),
             "system/decomposeParDict": foam.dictionary_text(decompose_dict(n_procs), obj="decomposeParDict")}
    for name, (v, t) in surfaces(g).items():
        files[f"constant/triSurface/{name}.stl"] = stl_text(name, v, t)
    _write(case, files)
    return n


def decompose_dict(n_procs):
    return {"numberOfSubdomains": n_procs, "method": "hierarchical",
            "coeffs": {"n": Vector((n_procs, 1, 1)), "order": "xyz"}}


def write_flow_case(case, pitch_deg, free_stream=None, n_iter=800, n_procs=2, sample_points=()):
    """Solver files of one pitch angle (the mesh is copied in by the runner)."""
    fs = validate_free_stream(free_stream or FreeStream())
    pitch = check_pitch(pitch_deg)
    for sub in ("system", "constant", "0"):
        os.makedirs(os.path.join(case, sub), exist_ok=True)
    files = {"system/controlDict": foam.dictionary_text(control_dict(n_iter), obj="controlDict"),
             "system/fvSchemes": foam.dictionary_text(fv_schemes(), obj="fvSchemes"),
             "system/fvSolution": foam.dictionary_text(fv_solution(), obj="fvSolution"),
             "system/decomposeParDict": foam.dictionary_text(decompose_dict(n_procs), obj="decomposeParDict"),
             "constant/transportProperties": foam.dictionary_text(
                 {"transportModel": "Newtonian", "nu": fs.nu_m2ps}, obj="transportProperties"),
             "constant/turbulenceProperties": foam.dictionary_text(
                 {"simulationType": "RAS",
                  "RAS": {"RASModel": "kOmegaSST", "turbulence": "on", "printCoeffs": "on"}},
                 obj="turbulenceProperties")}
    if len(sample_points):
        files["system/sampleWake"] = foam.dictionary_text(sample_dict(sample_points), obj="sampleWake")
    for name, text in field_files(fs, pitch).items():
        files[f"0/{name}"] = text
    _write(case, files)


def _write(case, files):
    for rel, text in files.items():
        path = os.path.join(case, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w") as f:
            f.write(text)
