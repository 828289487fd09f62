"""knotenv: a MuJoCo/Gymnasium environment for robotic carpet knotting.

Every env id is registered here, and only here: one knot env per entry of the knot
catalog (:mod:`knotenv.knots.catalog`), one per rung of its task ladder (:mod:`knotenv.knots.stages`:
``knotenv/SymmetricKnot-WrapFirst-v0`` ends with success once the first warp is wrapped; see
:func:`ladder_env_id`), plus the loom cycle.
"""

from gymnasium.envs.registration import register, registry

from knotenv.knots import catalog, stages
from knotenv.knots.catalog import KnotSpec

__version__ = "0.1.0"

LOOM_ENV_ID = "knotenv/LoomCycle-v0"


def ladder_env_id(spec: KnotSpec | str, stage: str) -> str:
    """The env id of the knot's ladder task that ends at ``stage``: the knot's id with the stage in CamelCase
    before the version (``knotenv/SymmetricKnot-v0``, ``wrap_first`` -> ``knotenv/SymmetricKnot-WrapFirst-v0``);
    the last stage (``holds``) is the knot's own id."""
    spec = catalog.get(spec) if isinstance(spec, str) else spec
    names = stages.stage_names(spec)
    stages.stage_index(spec, stage)  # ValueError naming the knot's stages
    if stage == names[-1]:
        return spec.env_id
    base, _, version = spec.env_id.rpartition("-")
    return f"{base}-{''.join(w.capitalize() for w in stage.split('_'))}-{version}"


def ladder_env_ids(spec: KnotSpec | str) -> dict[str, str]:
    """Stage name -> env id, for every stage of the knot's ladder (the last is the knot's own id)."""
    spec = catalog.get(spec) if isinstance(spec, str) else spec
    return {s: ladder_env_id(spec, s) for s in stages.stage_names(spec)}


def register_knot(spec: KnotSpec) -> KnotSpec:
    """Add a knot to the catalog and register its env id (``spec.env_id``) and its ladder's."""
    catalog.add(spec)
    for stage, env_id in ladder_env_ids(spec).items():
        if env_id not in registry:
            kwargs = {"target": spec.name} if env_id == spec.env_id else {"target": spec.name, "goal_stage": stage}
            register(id=env_id, entry_point="knotenv.envs.knot:KnotEnv", kwargs=kwargs, disable_env_checker=True)
    return spec


def unregister_knot(name: str) -> None:
    """Remove a knot and its env ids (for throw-away knots in tests)."""
    spec = catalog.get(name)
    for env_id in ladder_env_ids(spec).values():
        registry.pop(env_id, None)
    catalog.remove(name)


for _spec in catalog.specs():
    register_knot(_spec)
register(id=LOOM_ENV_ID, entry_point="knotenv.envs.loom_cycle:LoomCycleEnv", disable_env_checker=True)
