"""Writes an IFC4 project of columns with ifcopenshell (a third-party writer), plus its truth.

    write_columns_ifc.py OUT.ifc TRUTH.json [--units mm|m] [--seed N]

The project (default millimetres; `--units m` for metres): site -> building -> storey, each placed
relative to its parent with its own offset and rotation about z, so that a reader that sums
translations without rotating them is metres off. On the storey stand rectangular columns (all
different widths and depths, none square) turned 0°, 15°, 90°, 37° and -120°, one of them with its
profile turned and shifted inside its extrusion, and round columns.

Placements are written by `ifcopenshell.api.geometry.edit_object_placement` from world matrices
(it writes each relative to the parent's placement; the script checks that it did). The truth is
computed from this script's own numpy matrices, not read back from the IFC, and checked against
`ifcopenshell.util.placement.get_local_placement`.

TRUTH.json: {"units": "mm"|"m", "columns": [{"name", "global_id", "shape": "rect"|"round",
"width_m", "depth_m" | "diameter_m", "base_m": [x, y, z] (centre of the base, world metres),
"yaw_rad" (heading of the rectangle's width axis, in (-pi, pi]), "height_m"}]}.
"""

import argparse
import json
import math
import random
import uuid

import numpy as np

import ifcopenshell
import ifcopenshell.api.aggregate
import ifcopenshell.api.context
import ifcopenshell.api.geometry
import ifcopenshell.api.project
import ifcopenshell.api.root
import ifcopenshell.api.spatial
import ifcopenshell.api.unit
import ifcopenshell.guid
import ifcopenshell.util.placement

# (offset in the parent, metres; rotation about z, degrees), each relative to the level above.
SITE = ((312.5, -148.25, 41.0), 28.0)
BUILDING = ((14.0, 6.5, 0.75), -17.0)
STOREY = ((3.0, -2.0, 3.6), 63.0)

# name, shape, sizes (m), position on the storey (m), yaw on the storey (deg), height (m);
# optional profile offset (m) and rotation (deg) inside the extrusion.
COLUMNS = [
    ("CA1", "rect", (0.40, 0.60), (0.0, 0.0, 0.0), 0.0, 3.20, None),
    ("CA2", "rect", (0.30, 0.55), (6.0, 0.0, 0.0), 15.0, 3.25, None),
    ("CA3", "rect", (0.45, 0.80), (12.0, 1.5, 0.0), 90.0, 2.95, None),
    ("CB1", "rect", (0.35, 0.50), (0.0, 8.0, 0.1), 37.0, 3.10, None),
    ("CB2", "rect", (0.25, 0.70), (6.0, 8.0, 0.0), -120.0, 3.40, ((0.12, -0.05), 25.0)),
    ("RB3", "round", (0.50,), (12.0, 8.0, 0.0), 0.0, 3.30, None),
    ("RC1", "round", (0.35,), (-4.0, 4.0, 0.0), 44.0, 2.80, ((0.2, 0.1), 0.0)),
]


def rz(deg, offset):
    """A 4x4 rigid transform: rotation about z by `deg`, then translation by `offset` (m)."""
    a = math.radians(deg)
    m = np.eye(4)
    m[:2, :2] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
    m[:3, 3] = offset
    return m


def wrap(a):
    """An angle in (-pi, pi]."""
    a = math.atan2(math.sin(a), math.cos(a))
    return math.pi if a == -math.pi else a


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("out_ifc")
    parser.add_argument("truth_json")
    parser.add_argument("--units", choices=["mm", "m"], default="mm")
    parser.add_argument("--seed", type=int, default=20260103)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    scale = 1000.0 if args.units == "mm" else 1.0  # file units per metre

    model = ifcopenshell.api.project.create_file(version="IFC4")
    project = ifcopenshell.api.root.create_entity(model, ifc_class="IfcProject", name="Columns")
    if args.units == "mm":
        ifcopenshell.api.unit.assign_unit(model)  # ifcopenshell's default: millimetres
    else:
        metre = ifcopenshell.api.unit.add_si_unit(model, unit_type="LENGTHUNIT")
        ifcopenshell.api.unit.assign_unit(model, units=[metre])
    model3d = ifcopenshell.api.context.add_context(model, context_type="Model")
    body = ifcopenshell.api.context.add_context(
        model, context_type="Model", context_identifier="Body", target_view="MODEL_VIEW", parent=model3d
    )

    def guid():
        return ifcopenshell.guid.compress(uuid.UUID(int=rng.getrandbits(128)).hex)

    project.GlobalId = guid()

    world_from = {}
    parent, parent_matrix = project, np.eye(4)
    levels = []
    for ifc_class, name, (offset, deg) in [
        ("IfcSite", "Site", SITE),
        ("IfcBuilding", "Building", BUILDING),
        ("IfcBuildingStorey", "Storey", STOREY),
    ]:
        level = ifcopenshell.api.root.create_entity(model, ifc_class=ifc_class, name=name)
        level.GlobalId = guid()
        ifcopenshell.api.aggregate.assign_object(model, relating_object=parent, products=[level])
        matrix = parent_matrix @ rz(deg, offset)
        ifcopenshell.api.geometry.edit_object_placement(model, product=level, matrix=matrix.copy(), is_si=True)
        world_from[name] = matrix
        levels.append(level)
        parent, parent_matrix = level, matrix
    storey = levels[-1]

    truth = []
    for name, shape, sizes, at, deg, height, profile_at in COLUMNS:
        column = ifcopenshell.api.root.create_entity(model, ifc_class="IfcColumn", name=name)
        column.GlobalId = guid()
        column.Tag = name
        ifcopenshell.api.spatial.assign_container(model, relating_structure=storey, products=[column])
        world_from_column = world_from["Storey"] @ rz(deg, at)
        ifcopenshell.api.geometry.edit_object_placement(
            model, product=column, matrix=world_from_column.copy(), is_si=True
        )
        (px, py), pdeg = profile_at or ((0.0, 0.0), 0.0)
        pa = math.radians(pdeg)
        position = model.createIfcAxis2Placement2D(
            model.createIfcCartesianPoint((px * scale, py * scale)),
            model.createIfcDirection((math.cos(pa), math.sin(pa))) if pdeg else None,
        )
        if shape == "rect":
            profile = model.createIfcRectangleProfileDef(
                "AREA", None, position, sizes[0] * scale, sizes[1] * scale
            )
        else:
            profile = model.createIfcCircleProfileDef("AREA", None, position, sizes[0] / 2 * scale)
        solid = model.createIfcExtrudedAreaSolid(
            profile,
            model.createIfcAxis2Placement3D(model.createIfcCartesianPoint((0.0, 0.0, 0.0)), None, None),
            model.createIfcDirection((0.0, 0.0, 1.0)),
            height * scale,
        )
        rep = model.createIfcShapeRepresentation(body, "Body", "SweptSolid", [solid])
        ifcopenshell.api.geometry.assign_representation(model, product=column, representation=rep)

        # Truth from this script's matrices: the profile origin at the start of the extrusion.
        base = world_from_column @ np.array([px, py, 0.0, 1.0])
        record = {
            "name": name,
            "global_id": column.GlobalId,
            "shape": shape,
            "base_m": [float(v) for v in base[:3]],
            "yaw_rad": wrap(math.radians(SITE[1] + BUILDING[1] + STOREY[1] + deg + pdeg)),
            "height_m": height,
        }
        if shape == "rect":
            record.update(width_m=sizes[0], depth_m=sizes[1])
        else:
            record.update(diameter_m=sizes[0])
        truth.append(record)

        # ifcopenshell's own reading agrees, and the placement is relative to the storey's.
        placement = column.ObjectPlacement
        assert placement.PlacementRelTo == storey.ObjectPlacement, "column placement not relative"
        local = np.array(ifcopenshell.util.placement.get_local_placement(placement))
        local[:3, 3] /= scale
        assert np.allclose(local, world_from_column, atol=1e-9), (name, local, world_from_column)

    site, building = levels[0], levels[1]
    assert site.ObjectPlacement.PlacementRelTo is None
    assert building.ObjectPlacement.PlacementRelTo == site.ObjectPlacement
    assert storey.ObjectPlacement.PlacementRelTo == building.ObjectPlacement
    relative = storey.ObjectPlacement.RelativePlacement.Location.Coordinates
    assert np.allclose(np.array(relative) / scale, STOREY[0]), relative

    model.write(args.out_ifc)
    with open(args.truth_json, "w") as f:
        json.dump({"units": args.units, "columns": truth}, f, indent=1)


if __name__ == "__main__":
    main()
