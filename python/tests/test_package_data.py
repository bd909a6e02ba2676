"""The installed package carries the bundled data it needs, identical to the repository's."""

import darts
from conftest import REPO


def test_the_package_data_mirrors_the_repository():
    installed = darts.data_dir()
    for folder, names in {
        "templates": [p.name for p in (REPO / "data" / "templates").iterdir()],
        "cgal_arap": [p.name for p in (REPO / "data" / "cgal_arap").iterdir()],
        "makehuman": ["body_apose.obj", "rig.cmu_mb.json", "rig_joints.json", "weights.cmu_mb.json", "LICENSE-CC0.md"],
        "motion": [p.name for p in (REPO / "data" / "motion").iterdir()],
    }.items():
        assert names
        for name in names:
            got = (installed / folder / name).read_bytes()
            assert got == (REPO / "data" / folder / name).read_bytes(), f"{folder}/{name}"


def test_every_public_name_is_documented_with_its_shapes():
    import inspect

    for name in darts.__all__:
        obj = getattr(darts, name)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            doc = inspect.getdoc(obj)
            assert doc and len(doc) > 20, name
    for f in [darts.cotmatrix, darts.massmatrix, darts.read_triangle_mesh, darts.fit, darts.ARAP.solve]:
        doc = inspect.getdoc(f)
        assert "Parameters" in doc and "Returns" in doc, f.__name__
    assert "(n, 3)" in inspect.getdoc(darts.read_triangle_mesh)
