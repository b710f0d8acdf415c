"""The OpenFOAM case writer (no OpenFOAM needed) and the committed CFD wake dataset."""
import math
import os

import numpy as np
import pytest

from airlaunch_jax.wake.cfd import (CarrierGeometry, FreeStream, GeometryError, load_wake_dataset, surfaces,
                               write_flow_case, write_mesh_case)
from airlaunch_jax.wake.cfd import foam
from airlaunch_jax.wake.cfd.dataset import DATASET_PATH, FIELDS
from airlaunch_jax.wake.cfd.geometry import open_edges, signed_volume

MESH_FILES = ["system/blockMeshDict", "system/snappyHexMeshDict", "system/controlDict", "system/fvSchemes",
              "system/fvSolution", "system/decomposeParDict", "constant/triSurface/hold.stl",
              "constant/triSurface/forward.stl", "constant/triSurface/tail.stl"]
FLOW_FILES = ["system/controlDict", "system/fvSchemes", "system/fvSolution", "system/decomposeParDict",
              "system/sampleWake", "constant/transportProperties", "constant/turbulenceProperties",
              "0/U", "0/p", "0/k", "0/omega", "0/nut"]


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    root = tmp_path_factory.mktemp("cfd")
    write_mesh_case(str(root / "mesh"), mesh="coarse")
    pts = np.array([[-10.0, 0.02, -5.0], [3.0, 1.0, 2.0]])
    write_flow_case(str(root / "flow"), 6.5, n_iter=50, sample_points=pts)
    return root


def test_parser_round_trip_and_errors():
    text = foam.dictionary_text({"a": 1, "b": {"c": foam.Vector((1.0, 0.0, -2.5)), "d": "word"},
                                 "e": [foam.Vector((1, 2)), foam.Vector((3, 4))]})
    d = foam.parse(text)
    assert d["a"] == 1 and d["b"]["c"] == [1.0, 0.0, -2.5] and d["b"]["d"] == "word"
    assert d["e"] == [[1, 2], [3, 4]]
    with pytest.raises(foam.FoamSyntaxError):
        foam.parse("a { b 1; ")
    with pytest.raises(foam.FoamSyntaxError):
        foam.parse("a 1")
    with pytest.raises(foam.FoamSyntaxError):
        foam.parse("a (1 2; }")


def test_mesh_case_complete_and_parses(cases):
    for rel in MESH_FILES:
        assert os.path.getsize(cases / "mesh" / rel) > 0, rel
    bmd = foam.read(cases / "mesh/system/blockMeshDict")
    kinds = {name: body["type"] for name, body in zip(bmd["boundary"][0::2], bmd["boundary"][1::2])}
    assert kinds == {"farfield": "patch", "symmetry": "symmetry"}
    lo, hi = bmd["vertices"][0], bmd["vertices"][-1]
    assert lo[1] == 0.0 and hi[1] > 50.0          # half model: y from the symmetry plane
    snappy = foam.read(cases / "mesh/system/snappyHexMeshDict")
    assert set(snappy["castellatedMeshControls"]["refinementSurfaces"]) == {"hold", "forward", "tail"}
    loc = snappy["castellatedMeshControls"]["locationInMesh"]
    assert lo[0] < loc[0] < hi[0] and 0 < loc[1] < hi[1] and lo[2] < loc[2] < hi[2]


def test_flow_case_free_stream_and_model(cases):
    for rel in FLOW_FILES:
        assert os.path.getsize(cases / "flow" / rel) > 0, rel
    u = foam.read(cases / "flow/0/U")
    far = u["boundaryField"]["farfield"]
    assert far["type"] == "freestreamVelocity"
    assert far["freestreamValue"][0] == "uniform"
    a = math.radians(6.5)
    np.testing.assert_allclose(far["freestreamValue"][1], [-210 * math.cos(a), 0.0, 210 * math.sin(a)],
                               rtol=1e-9)
    assert u["boundaryField"]["symmetry"]["type"] == "symmetry"
    for name in ("p", "k", "omega", "nut"):
        d = foam.read(cases / f"flow/0/{name}")
        assert set(d["boundaryField"]) == {"farfield", "symmetry", '(hold|forward|tail).*'}, name
    turb = foam.read(cases / "flow/constant/turbulenceProperties")
    assert turb["simulationType"] == "RAS" and turb["RAS"]["RASModel"] == "kOmegaSST"
    nu = foam.read(cases / "flow/constant/transportProperties")["nu"]
    assert nu == pytest.approx(1.458e-5 / 0.4135, rel=1e-9)
    sample = foam.read(cases / "flow/system/sampleWake")
    assert sample["sets"][1]["points"] == [[-10.0, 0.02, -5.0], [3.0, 1.0, 2.0]]


def test_stl_surfaces_closed_and_outward():
    for name, (v, t) in surfaces(CarrierGeometry()).items():
        assert open_edges(t) == 0, name
        assert signed_volume(v, t) > 0, name
    # a surface with one triangle removed is caught
    v, t = surfaces(CarrierGeometry())["tail"]
    assert open_edges(t[1:]) == 3


def test_hold_surface_spans_the_hold():
    g = CarrierGeometry()
    v, _ = surfaces(g)["hold"]
    assert v[:, 0].min() == pytest.approx(0.0)
    assert v[:, 0].max() == pytest.approx(g.ramp_length_m + g.floor_length_m + 0.5)
    assert v[:, 2].max() == pytest.approx(g.fuselage_centre_height_m + 0.5 * g.fuselage_diameter_m, abs=0.02)


@pytest.mark.parametrize("field_name, value, text", [
    ("fuselage_diameter_m", 1.0, "[2, 15]"),
    ("ramp_length_m", float("nan"), "[0.5, 15]"),
    ("tail_opening_rise_m", -1.0, "[0, 6]"),
])
def test_bad_geometry_names_field_value_and_range(field_name, value, text):
    with pytest.raises(GeometryError) as e:
        surfaces(CarrierGeometry(**{field_name: value}))
    assert field_name in str(e.value) and text in str(e.value) and repr(value) in str(e.value)


def test_hold_must_fit_in_fuselage():
    with pytest.raises(GeometryError, match="does not fit"):
        surfaces(CarrierGeometry(fuselage_diameter_m=6.0))


def test_bad_pitch_and_free_stream(tmp_path):
    with pytest.raises(ValueError, match=r"pitch_deg = 30.*\[-5, 15\]"):
        write_flow_case(str(tmp_path / "a"), 30.0)
    with pytest.raises(ValueError, match=r"FreeStream.speed_mps = 1000.*\[10, 320\]"):
        write_flow_case(str(tmp_path / "b"), 5.0, free_stream=FreeStream(speed_mps=1000.0))


@pytest.fixture(scope="module")
def ds():
    return load_wake_dataset()


def test_dataset_arrays_and_shapes(ds):
    n = (len(ds.pitch_deg), len(ds.x_m), len(ds.y_m), len(ds.z_m))
    for name in FIELDS:
        a = getattr(ds, name)
        assert a.shape == n and a.dtype == np.float32, name
        assert np.isfinite(a[:, ~ds.solid_mask]).all(), name
        assert np.isnan(a[:, ds.solid_mask]).all(), name
    assert ds.solid_mask.shape == n[1:]
    assert 0 < ds.solid_mask.mean() < 0.2
    assert {3.0, 5.0, 8.0} <= set(np.round(ds.pitch_deg, 3)) and len(ds.pitch_deg) >= 5
    assert ds.x_m.min() <= -55 and ds.x_m.max() >= 26 and ds.y_m.min() == 0 and ds.y_m.max() >= 8
    assert ds.z_m.min() <= -38 and ds.z_m.max() >= 8
    for key in ("solver", "openfoam_version", "mesh", "geometry", "free_stream", "date"):
        assert key in ds.metadata
    assert ds.metadata["geometry"] == dict(sorted(vars(CarrierGeometry()).items()))
    assert os.path.getsize(DATASET_PATH) < 5e6


def test_dataset_free_stream_far_from_carrier(ds):
    # far below the carrier (40 m) ahead and behind the sill: the undisturbed free stream
    ix = [0, len(ds.x_m) - 1]
    for i, a in enumerate(np.radians(ds.pitch_deg)):
        for j in ix:
            u, w = ds.u_over_v[i, j, -1, 0], ds.w_over_v[i, j, -1, 0]
            assert abs(u + math.cos(a)) < 0.005 and abs(w - math.sin(a)) < 0.005, (ds.pitch_deg[i], j)


def test_dataset_hold_is_shielded(ds):
    # inside the hold, forward of the ramp, the air is nearly still relative to the carrier
    x, y, z = ds.x_m, ds.y_m, ds.z_m
    sel = np.ix_(np.arange(len(ds.pitch_deg)), (x > 8) & (x < 24), y < 2.0, (z > 0.5) & (z < 3.5))
    s = ds.speed_ratio[sel]
    assert np.isfinite(s).all()
    assert np.median(s) < 0.05


def test_cli_says_how_to_install_openfoam(tmp_path, monkeypatch, capsys):
    from airlaunch_jax.cli import main
    monkeypatch.setenv("PATH", str(tmp_path))          # no OpenFOAM programs on PATH
    assert main(["wake-cfd", "--out", str(tmp_path / "w"), "--angles", "5"]) == 2
    err = capsys.readouterr().err
    assert "apt-get install openfoam" in err and "snappyHexMesh" in err
