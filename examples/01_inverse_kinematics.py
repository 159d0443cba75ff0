"""01: inverse and forward kinematics of one platform pose, checked against the lab plant.

Run: ``python examples/01_inverse_kinematics.py``. SI units in the code, mm and degrees in the printout.
"""

from __future__ import annotations

import math

from magbot6d import OutOfWorkspace, forward_kinematics, inverse_kinematics
from magbot6d.config import load_plant
from magbot6d.workspace import check_pose, full_rotation_poses


def show(label: str, pose: tuple[float, ...]) -> None:
    x, y, z, a, b, g = pose
    print(
        f"{label}: x = {x * 1e3:.1f} mm, y = {y * 1e3:.1f} mm, z = {z * 1e3:.1f} mm, "
        f"alpha = {math.degrees(a):.2f} deg, beta = {math.degrees(b):.2f} deg, gamma = {math.degrees(g):.2f} deg"
    )


def main() -> None:
    plant = load_plant("lab")

    # The paper's set pose: platform centre above the middle of the 4 x 3 tile lab, lowest height.
    pose = (0.480, 0.360, 0.205, 0.0, 0.0, 0.0)
    mover1, mover2 = inverse_kinematics(pose)
    show("platform", pose)
    for name, m in (("mover 1", mover1), ("mover 2", mover2)):
        print(f"  {name}: x = {m.x * 1e3:.3f} mm, y = {m.y * 1e3:.3f} mm, gamma = {math.degrees(m.gamma):.3f} deg")
    print(f"  mover distance d_m = {math.hypot(mover2.x - mover1.x, mover2.y - mover1.y) * 1e3:.1f} mm")
    show("forward kinematics gives back", forward_kinematics(mover1, mover2))

    # A 14 deg tilt needs 117.6 deg of mover-1 yaw: allowed by the mechanism, not by the lab's tiles here ...
    tilted = (0.480, 0.360, 0.205, math.radians(14.0), 0.0, 0.0)
    print(f"\nmover 1 yaw for alpha = 14 deg: {math.degrees(inverse_kinematics(tilted)[0].gamma):.1f} deg")
    try:
        check_pose(tilted, plant)
    except OutOfWorkspace as error:
        print(f"on the lab plant: {error.limit}: {error}")

    # ... but it is on the 45 deg diagonal, where both movers sit on tile centres and may turn fully.
    spot = full_rotation_poses(plant)[0]
    tilted_on_spot = (spot.x, spot.y, spot.z, math.radians(14.0), math.radians(-14.0), spot.gamma)
    mover1, mover2 = check_pose(tilted_on_spot, plant)
    show("\ntilted on a rotation spot", tilted_on_spot)
    print(f"  mover yaws: {math.degrees(mover1.gamma):.1f} deg and {math.degrees(mover2.gamma):.1f} deg")


if __name__ == "__main__":
    main()
