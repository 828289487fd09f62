"""Per-geom contact parameters (no global ``mjENBL_OVERRIDE``).

MuJoCo combines the parameters of two touching geoms as follows: if their
``priority`` differs, the higher-priority geom's friction, solref and solimp are
used; if it is equal, friction is the element-wise *max* (``opt.fricmix``, default) and solref/solimp
are averaged (``opt.solmix``, default; MuJoCo 4.1 replaced the per-geom ``solmix`` weights, which
were all 1 here, by these global rules). Max-combination would make every yarn contact as grippy as
the grippiest partner, so the scene sets the mechanism deliberately:

* every geom that touches the yarn (warps, fell and weft, finger pads, pusher
  comb, the neighbour knot) has ``priority`` 1, so **its** friction is the friction of its contact
  with the yarn: ``warp.friction`` is the yarn–warp coefficient,
  ``fell.friction`` the yarn–fell one, ``weaver.friction`` the yarn–tool one;
* yarn geoms have ``priority`` 0, so ``yarn.friction`` is used only where yarn
  touches yarn (both sides equal);
* all of these geoms carry the stiff contact crutch ``sim.contact`` (its ``solref`` and
  ``solimp``, identical on both sides, so no mixing happens), except the
  neighbour knot (loom only), whose compliant ``fell.neighbour_knot_contact``
  rules its contacts with the yarn (its priority is higher) and are averaged with the
  tools' (equal priority).
"""

from __future__ import annotations

import mujoco

from knotenv.config import KnotEnvConfig

TORSION, ROLLING = 0.005, 1e-4  # torsional and rolling coefficients (unused at condim 3)


# a colliding geom's contact role, by the prefix of its name (the part of the scene that built it)
ROLE_OF_PREFIX = {
    "yarn/": "yarn",
    "loom/": "warp",
    "fell/": "fell",
    "weaver/": "weaver",
    "carpet/": "carpet",
    "weft/dent": "sley",  # the sley's dents (built with the weft, so before "weft/")
    "weft/": "weft",
}


def _role(name: str) -> str | None:
    return next((role for prefix, role in ROLE_OF_PREFIX.items() if name.startswith(prefix)), None)


def apply_contact_params(spec: mujoco.MjSpec, cfg: KnotEnvConfig) -> None:
    """Set friction, priority, solref and solimp on every colliding geom of the knot scene."""
    mu = {
        "yarn": cfg.yarn.friction,
        "warp": cfg.warp.friction,
        "fell": cfg.fell.friction,
        "weaver": cfg.weaver.friction,
        "carpet": cfg.yarn.friction,  # the neighbour knot is wool too
        "weft": cfg.weft.friction,
        "sley": cfg.weft.friction if cfg.weft.dent_friction < 0 else cfg.weft.dent_friction,
    }
    solref, solimp = cfg.sim.contact.mujoco()
    spec.option.fricmix = mujoco.mjtFricMix.mjFRICMIX_MAX  # the rules this module is written for (MuJoCo's defaults)
    spec.option.solmix = mujoco.mjtSolMix.mjSOLMIX_AVERAGE
    for g in spec.geoms:
        if g.contype == 0 and g.conaffinity == 0:
            continue
        role = _role(g.name)
        if role is None:
            raise ValueError(f"colliding geom {g.name!r} has no contact role (prefix one of {list(ROLE_OF_PREFIX)})")
        g.friction = [mu[role], TORSION, ROLLING]
        # the weft's friction rules its contacts with the warps too; the dents' their contacts with the weft
        g.priority = {"yarn": 0, "weft": 2, "sley": 3}.get(role, 1)
        if role == "carpet":  # the neighbour knot: its own (priority-1) contact softness
            g.solref, g.solimp = cfg.fell.neighbour_knot_contact.mujoco()
        else:
            g.solref, g.solimp = solref, solimp
