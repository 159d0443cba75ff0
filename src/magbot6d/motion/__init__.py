"""Motion: platform paths, timing to the movers' limits, the safety guard and the closed-loop run.

Submodules (import what you need; nothing here imports MuJoCo):

* :mod:`~magbot6d.motion.trajectory` -- :class:`PlatformTrajectory`, sampled pose/velocity/acceleration;
* :mod:`~magbot6d.motion.paths` -- analytic paths (circle + sine z, helix, tilt, line);
* :mod:`~magbot6d.motion.timing` -- :class:`MotionLimits`, time laws, ruckig point-to-point moves;
* :mod:`~magbot6d.motion.motions` -- the paper's motions and its single-axis protocol, ready to run;
* :mod:`~magbot6d.motion.guard` -- :func:`check_trajectory`, run before anything moves;
* :mod:`~magbot6d.motion.run` -- :func:`run` and :class:`RunRecord`.
"""

from magbot6d.motion.trajectory import MoverTrajectory, PlatformTrajectory, Segment, concatenate

__all__ = ["MoverTrajectory", "PlatformTrajectory", "Segment", "concatenate"]
