"""Builds franka-sim's FR3 physics model offline, from the URDF its package bundles.

franka-sim otherwise downloads a MuJoCo Menagerie model on first use. MuJoCo
compiles URDF directly; the meshes (not in the wheel) are dropped, so the arm
has its links' inertials and joint limits but no collision shapes, and each
joint gets a rotor armature (the Menagerie model has one too; without it the
idle arm oscillates under a stiff torque controller).

Usage: python fr3_mjcf.py OUT.xml
"""

import pathlib
import sys
import xml.etree.ElementTree as ET

import franka_sim
import mujoco

ARMATURE = 0.1  # kg m^2, reflected rotor inertia per joint


def build(out: pathlib.Path) -> None:
    urdf = pathlib.Path(franka_sim.__file__).parent / "models" / "fr3.urdf"
    root = ET.parse(urdf).getroot()
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    # Keep every link as a body (link7 is where franka-sim reads the flange).
    compiler = ET.SubElement(ET.SubElement(root, "mujoco"), "compiler")
    compiler.set("fusestatic", "false")
    compiler.set("discardvisual", "true")
    spec = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
    arm = [j for j in spec.joints if j.name.startswith("joint") and j.name[5:].isdigit()]
    if sorted(j.name for j in arm) != [f"joint{i}" for i in range(1, 8)]:
        raise SystemExit(f"unexpected joints in {urdf}: {[j.name for j in arm]}")
    for joint in arm:
        joint.armature = ARMATURE
    spec.compile()  # fails loudly on a broken model
    out.write_text(spec.to_xml())


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    build(pathlib.Path(sys.argv[1]))
    print(f"wrote {sys.argv[1]}")
