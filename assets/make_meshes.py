"""Make the rig's visual meshes with trimesh (run from anywhere: python assets/make_meshes.py).

Dimensions are those of the Chipka et al. (2017) dynamometer as far as the seed paper gives them
(2.5 in bore, 1 in rod, FAM L0 = 0.127 m, r0 = 6.35 mm); the rest are drawn to look right.
Every mesh has its origin where mjcf/dynamometer.xml places it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent


def barrel() -> trimesh.Trimesh:
    """Cylinder barrel, 0.26 m tall, standing on z = 0, with end caps and tie rods."""
    tube = trimesh.creation.annulus(r_min=0.0335, r_max=0.043, height=0.22)
    tube.apply_translation([0, 0, 0.13])
    parts = [tube]
    for z in (0.01, 0.25):
        cap = trimesh.creation.box(extents=[0.1, 0.1, 0.02])
        cap.apply_translation([0, 0, z])
        parts.append(cap)
    for sx in (-1, 1):
        for sy in (-1, 1):
            rod = trimesh.creation.cylinder(radius=0.004, height=0.24, sections=12)
            rod.apply_translation([0.04 * sx, 0.04 * sy, 0.13])
            parts.append(rod)
    return trimesh.util.concatenate(parts)


def upright() -> trimesh.Trimesh:
    """A 30 x 30 mm aluminium profile, 0.62 m tall, with its four T-slots cut as grooves."""
    outline = []
    for k in range(4):  # square with a slot in each face
        c, s = np.cos(k * np.pi / 2), np.sin(k * np.pi / 2)
        face = np.array([[0.015, -0.015], [0.015, -0.004], [0.011, -0.004], [0.011, 0.004],
                         [0.015, 0.004], [0.015, 0.015]])
        outline.extend(face @ np.array([[c, s], [-s, c]]))
    outline = np.array(outline)
    n = len(outline)
    h = 0.62
    verts = np.vstack([np.c_[outline, np.zeros(n)], np.c_[outline, np.full(n, h)],
                       [[0, 0, 0], [0, 0, h]]])
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces += [[i, j, n + j], [i, n + j, n + i], [2 * n, j, i], [2 * n + 1, n + i, n + j]]
    mesh = trimesh.Trimesh(verts, faces, process=True)
    mesh.fix_normals()
    return mesh


def crosshead() -> trimesh.Trimesh:
    """Crosshead beam spanning the uprights, with the FAM anchor boss below its centre."""
    beam = trimesh.creation.box(extents=[0.06, 0.26, 0.03])
    beam.apply_translation([0, 0, 0.015])
    boss = trimesh.creation.cylinder(radius=0.012, height=0.012, sections=24)
    boss.apply_translation([0, 0, -0.004])
    return trimesh.util.concatenate([beam, boss])


def clevis() -> trimesh.Trimesh:
    """Clevis on top of the load cell: a base block, two cheeks and the pin."""
    base = trimesh.creation.box(extents=[0.03, 0.03, 0.01])
    base.apply_translation([0, 0, 0.005])
    parts = [base]
    for sy in (-1, 1):
        cheek = trimesh.creation.box(extents=[0.03, 0.005, 0.03])
        cheek.apply_translation([0, 0.011 * sy, 0.025])
        parts.append(cheek)
    pin = trimesh.creation.cylinder(radius=0.003, height=0.03, sections=16)
    pin.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    pin.apply_translation([0, 0, 0.03])
    parts.append(pin)
    return trimesh.util.concatenate(parts)


def fam_bladder(l0: float = 0.127, r0: float = 0.00635) -> trimesh.Trimesh:
    """The FAM at rest: braided bladder of radius r0 between two end fittings, hanging down from
    z = 0 to z = -L0. Viewers rescale it radially with contraction (constant braid length)."""
    fitting = 0.012
    z = np.linspace(-fitting, -(l0 - fitting), 24)
    profile = [[0.0, 0.0], [0.008, 0.0], [0.008, -fitting], *[[r0, zi] for zi in z],
               [0.008, -(l0 - fitting)], [0.008, -l0], [0.0, -l0]]
    return trimesh.creation.revolve(np.array(profile), sections=32)


def main() -> None:
    for name, make in [("barrel", barrel), ("upright", upright), ("crosshead", crosshead),
                       ("clevis", clevis), ("fam_bladder", fam_bladder)]:
        mesh = make()
        mesh.export(HERE / f"{name}.stl")
        print(f"{name}.stl: {len(mesh.faces)} faces, extents {np.round(mesh.extents, 4)}")


if __name__ == "__main__":
    main()
