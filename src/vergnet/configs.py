"""Hydra's side of the configuration: structured-config schemas and the start-up key check.

``register()`` puts the project's dataclasses into Hydra's ConfigStore as ``schema/<name>``, so
a group file starts from the dataclass (``defaults: [/schema/decode, _self_]``) and holds only what
differs from it: every default lives in one place, the code. Nodes built on a schema are typed and
closed: ``decode.min_distnace=5`` or ``+decode.foo=1`` is a composition error naming the key.

``check_overrides(cfg, overrides)`` catches what a schema cannot: a ``+key=value`` that adds a key
nothing reads (``+optimizer.lrr=0.1``, the form Hydra's own error message suggests, used to run
with no effect). Entry points call both before anything runs. This module imports Hydra and no
torch (the schemas live in torch-free modules), so ``--help``, ``--cfg`` and shell completion are
quick; the robot path (``vergnet.inference``) never imports it.
"""

from __future__ import annotations

import difflib
import inspect

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from vergnet.config import register_resolvers
from vergnet.data.lowlight_config import LowLightConfig
from vergnet.decode_config import DecodeConfig
from vergnet.losses.config import EnhancementConfig, LossConfig
from vergnet.metrics.config import MetricConfig

SCHEMAS = {
    "decode": DecodeConfig,
    "lowlight": LowLightConfig,
    "metric": MetricConfig,
    "loss": LossConfig,
    "enhancement": EnhancementConfig,
}
# Config groups that may be ADDED with "+group=option" (they are not in the defaults list).
ADDABLE_GROUPS = ("ablation", "experiment", "hparams_search", "debug", "local")
# Nodes passed as keyword arguments to a callable: an unknown key fails there, with its name.
CALLABLE_NODES = ("data", "trainer", "model.net", "callbacks", "logger")


def register() -> None:
    """Register the OmegaConf resolvers and the schemas (idempotent)."""
    register_resolvers()
    store = ConfigStore.instance()
    for name, cls in SCHEMAS.items():
        node = OmegaConf.structured(cls)  # typed and closed: unknown keys are errors
        OmegaConf.set_readonly(node, False)  # frozen dataclasses (LowLightConfig) are still schemas
        store.store(group="schema", name=name, node=node)


class ConfigKeyError(ValueError):
    """A command-line key that would have no effect."""


def _close(name: str, options) -> str:
    near = difflib.get_close_matches(name, [o for o in options if o != name], n=1)
    return f" (did you mean {near[0]!r}?)" if near else ""


def _partial_params(node) -> set[str] | None:
    """Keyword names a ``_target_`` callable accepts; None when it takes ``**kwargs``."""
    from vergnet.checkpoint import _import

    params = inspect.signature(_import(node["_target_"])).parameters
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return None
    return set(params)


def check_overrides(cfg: DictConfig, overrides: list[str]) -> None:
    """Refuse ``+key=value`` overrides whose key nothing will read; names the key."""
    for item in overrides:
        if not item.startswith("+") or item.startswith("++"):
            continue
        key = item[1:].split("=", 1)[0]
        parts = key.split(".")
        if parts[0] in ADDABLE_GROUPS or parts[0].split("@")[0] in ADDABLE_GROUPS:
            continue
        if len(parts) == 1:
            raise ConfigKeyError(
                f"+{key}: adds a top-level key that nothing reads{_close(key, cfg.keys())}; "
                "use key=value for an existing key"
            )
        if any(key.startswith(node + ".") for node in CALLABLE_NODES):
            continue  # checked when the node is instantiated
        parent = OmegaConf.select(cfg, ".".join(parts[:-1]))
        leaf = parts[-1]
        if isinstance(parent, DictConfig) and "_target_" in parent:
            accepted = _partial_params(parent)
            if accepted is not None and leaf not in accepted:
                target = parent["_target_"]
                raise ConfigKeyError(
                    f"+{key}: {target} has no parameter {leaf!r}{_close(leaf, accepted)}"
                )
            continue
        raise ConfigKeyError(
            f"+{key}: adds a key that nothing reads{_close(leaf, parent.keys() if parent else [])}"
            "; use key=value to change an existing key"
        )
