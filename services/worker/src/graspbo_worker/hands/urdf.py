"""URDF text for hands built from primitives, with fixed formatting (byte-identical files
every time ``graspbo assets`` runs)."""

from __future__ import annotations

from graspbo_worker.hands.base import LinkGeometry

__all__ = ["box_link", "capsule_link", "inertial", "joint", "limit", "number", "numbers"]


def number(x: float) -> str:
    # Fixed formatting keeps the generated URDF byte-identical across runs.
    return f"{x:.6f}".rstrip("0").rstrip(".") if x != 0 else "0"


def numbers(*xs: float) -> str:
    return " ".join(number(x) for x in xs)


def inertial(mass: float) -> str:
    i = mass * 1e-4
    return (
        f'    <inertial><mass value="{number(mass)}"/>'
        f'<inertia ixx="{number(i)}" ixy="0" ixz="0" iyy="{number(i)}" iyz="0" '
        f'izz="{number(i)}"/></inertial>\n'
    )


def box_link(name: str, geom: LinkGeometry, rgba: str, mass: float) -> str:
    origin = f'<origin xyz="{numbers(*geom.centre_m)}"/>'
    shape = f'<box size="{numbers(*geom.size_m)}"/>'
    return (
        f'  <link name="{name}">\n'
        + inertial(mass)
        + f"    <visual>{origin}<geometry>{shape}</geometry>"
        f'<material name="{name}_m"><color rgba="{rgba}"/></material></visual>\n'
        f"    <collision>{origin}<geometry>{shape}</geometry></collision>\n"
        "  </link>\n"
    )


def capsule_link(name: str, geom: LinkGeometry, rgba: str) -> str:
    length = geom.z1_m - geom.z0_m
    mid = (geom.z0_m + geom.z1_m) / 2
    shape = f'<capsule radius="{number(geom.radius_m)}" length="{number(length)}"/>'
    origin = f'<origin xyz="{numbers(0, 0, mid)}"/>'
    return (
        f'  <link name="{name}">\n'
        + inertial(0.1)
        + f"    <visual>{origin}<geometry>{shape}</geometry>"
        f'<material name="{name}_m"><color rgba="{rgba}"/></material></visual>\n'
        f"    <collision>{origin}<geometry>{shape}</geometry></collision>\n"
        "  </link>\n"
    )


def limit(lo: float, hi: float) -> str:
    return f'<limit lower="{number(lo)}" upper="{number(hi)}" effort="5" velocity="1"/>'


def joint(
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz: tuple[float, float, float],
    *,
    rpy: tuple[float, float, float] | None = None,
    axis: str | None = None,
    tail: str = "",
) -> str:
    """One ``<joint>`` line: the child's frame at ``xyz`` (turned by ``rpy``) in the parent's,
    its ``axis`` (``"x y z"``), then ``tail`` (the limit, a mimic)."""
    turn = "" if rpy is None else f' rpy="{numbers(*rpy)}"'
    along = "" if axis is None else f'<axis xyz="{axis}"/>'
    return (
        f'  <joint name="{name}" type="{kind}"><parent link="{parent}"/>'
        f'<child link="{child}"/><origin xyz="{numbers(*xyz)}"{turn}/>{along}{tail}</joint>\n'
    )
