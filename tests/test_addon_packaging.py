"""The extension as an artist installs it: the zip, its manifest, its wheels, registration."""

from __future__ import annotations

import subprocess
import sys
import tomllib
import zipfile

import pytest
from conftest import ADDON, ROOT, edit_with_active_face, load_addon, object_mode, open_fixture

bpy = pytest.importorskip("bpy")

REGIONS = ["forehead", "temple", "eyelid", "nose", "nose_tip", "cheek", "upper_lip",
           "lower_lip", "chin", "jaw"]  # fmt: skip
TYPES = ["abrasion", "laceration", "deep", "burn_partial", "burn_full"]


@pytest.fixture(scope="module")
def package(tmp_path_factory):
    """Run the project's packaging command (reusing the wheel setup.sh built) and open the zip."""
    out = tmp_path_factory.mktemp("pkg")
    subprocess.run(
        [sys.executable, str(ROOT / "scripts/package_addon.py"), "--no-build", "--out", str(out)],
        check=True,
    )
    (zip_path,) = out.glob("wound_synthesis-*.zip")
    return zip_path


def test_manifest_in_the_zip(package):
    with zipfile.ZipFile(package) as zf:
        names = set(zf.namelist())
        manifest = tomllib.loads(zf.read("blender_manifest.toml").decode())
    assert manifest["schema_version"] == "1.0.0"
    assert manifest["id"] == "wound_synthesis"
    assert manifest["type"] == "add-on"
    assert manifest["blender_version_min"] == "4.2.0"
    assert manifest["license"] == ["SPDX:GPL-3.0-or-later"]
    assert manifest["platforms"]
    assert manifest["wheels"], "the meshtag wheel must be listed"
    for wheel in manifest["wheels"]:
        assert wheel.startswith("./wheels/meshtag-") and "-abi3-" in wheel
        assert wheel[2:] in names, f"{wheel} is listed but not in the zip"
    for module in ("__init__.py", "wound.py", "operators.py", "properties.py", "ui.py",
                   "mesh_bridge.py", "material.py", "skin.py"):  # fmt: skip
        assert module in names
    assert not any("__pycache__" in n for n in names)


def test_zip_registers_and_unregisters_twice(package, tmp_path, addon):
    """Extract the zip and import it under another package name, as Blender does
    (``bl_ext.<repo>.wound_synthesis``): only relative imports make that work."""
    with zipfile.ZipFile(package) as zf:
        zf.extractall(tmp_path / "wound_synthesis")
    addon.unregister()  # the session's copy; the zip's copy registers the same classes
    try:
        module = load_addon("bl_ext_test_repo_wound_synthesis", tmp_path / "wound_synthesis")
        for _ in range(2):
            module.register()
            assert hasattr(bpy.types.Object, "wounds")
            assert bpy.ops.mesh.add_wound.get_rna_type().name == "Add Wound"
            assert hasattr(bpy.types, "VIEW3D_PT_wounds")
            module.unregister()
            assert not hasattr(bpy.types.Object, "wounds")
            assert not hasattr(bpy.types, "VIEW3D_PT_wounds")
            assert not hasattr(bpy.types, "MESH_OT_add_wound")
    finally:
        addon.register()
    assert hasattr(bpy.types.Object, "wounds")


def test_no_literal_package_names():
    mine = ("__init__", "wound", "operators", "properties", "ui", "mesh_bridge", "material", "skin")
    for path in (ADDON / f"{m}.py" for m in mine):
        text = path.read_text()
        assert "wound_synthesis" not in text.replace('"wound_synthesis"', ""), path
        assert "import wound_synthesis" not in text and "from wound_synthesis" not in text


def test_ui_entry_points(addon):
    panel = bpy.types.VIEW3D_PT_wounds
    assert (panel.bl_space_type, panel.bl_region_type, panel.bl_category) == (
        "VIEW_3D",
        "UI",
        "Wound",
    )
    menu = bpy.types.VIEW3D_MT_edit_mesh_faces
    ui = sys.modules[f"{addon.__name__}.ui"]
    assert ui.menu_func in menu._dyn_ui_initialize()
    op = bpy.types.MESH_OT_add_wound
    assert op.bl_options == {"REGISTER", "UNDO"}
    props = bpy.ops.mesh.add_wound.get_rna_type().properties
    for name in (
        "level",
        "region",
        "wound_type",
        "shape",
        "aspect",
        "angle",
        "depth_scale",
        "face",
    ):
        assert name in props
    assert [i.identifier for i in props["region"].enum_items] == REGIONS
    assert [i.identifier for i in props["wound_type"].enum_items] == TYPES


def test_skin_table_numbers(addon):
    skin = sys.modules[f"{addon.__name__}.skin"]
    assert list(skin.REGIONS) == REGIONS and list(skin.WOUND_TYPES) == TYPES
    assert skin.layers("temple") == (0.05, 0.93, 6.0)
    assert skin.layers("nose_tip") == (0.06, 2.35, 1.6)
    assert skin.centre_depth_mm("jaw", "laceration") == pytest.approx(0.05 + 0.97 + 1.5)
    assert skin.centre_depth_mm("upper_lip", "burn_full") == pytest.approx(0.06 + 1.2)
    assert skin.mm_to_scene_units(2.0, 0.01) == pytest.approx(0.2)
    w = skin.depth_fraction([0, 1, 2, 3, 4], 4)
    assert w[0] == 1.0 and w[-1] == 0.0 and (w[:-1] > w[1:]).all()
    assert skin.exposed_layer(2.0, "cheek") == "subcutis"
    assert skin.exposed_layer(0.5, "cheek") == "dermis"


class _Layout:
    """Records what a panel draws; checks every property it shows exists."""

    def __init__(self, log):
        self.log = log
        self.use_property_split = False

    def _child(self, *args, **kwargs):
        return _Layout(self.log)

    row = column = box = _child

    def prop(self, data, name, **kwargs):
        assert name in data.bl_rna.properties, name
        self.log.append(("prop", name))

    def operator(self, idname, **kwargs):
        module, name = idname.split(".")
        assert hasattr(getattr(bpy.ops, module), name), idname
        self.log.append(("operator", idname))

    def label(self, text="", **kwargs):
        self.log.append(("label", text))

    def template_list(self, listtype, list_id, data, prop, active_data, active_prop, **kwargs):
        assert prop in data.bl_rna.properties and active_prop in active_data.bl_rna.properties
        self.log.append(("list", prop))

    def template_ID(self, data, prop, **kwargs):
        assert prop in data.bl_rna.properties, prop
        self.log.append(("id", prop))

    def separator(self, **kwargs):
        pass


def test_sidebar_draws_the_active_wound(addon):
    obj = open_fixture("suzanne_tri.blend", "Suzanne")
    edit_with_active_face(obj, obj["seed_face"])
    bpy.ops.mesh.add_wound(level=3)
    object_mode()
    log = []
    panel = bpy.types.VIEW3D_PT_wounds
    assert panel.poll(bpy.context)
    panel.draw(type("P", (), {"layout": _Layout(log)})(), bpy.context)
    shown = [name for kind, name in log if kind == "prop"]
    assert shown[:7] == ["level", "region", "wound_type", "shape", "aspect", "angle", "depth_scale"]
    ops = [name for kind, name in log if kind == "operator"]
    assert {"mesh.add_wound", "mesh.remove_wound", "mesh.apply_wound"} <= set(ops)
    assert ("list", "wounds") in log
    assert any("Centre depth 2.55 mm" in text for kind, text in log if kind == "label")
