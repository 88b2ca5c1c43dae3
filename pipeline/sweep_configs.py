"""Sweep job configs derived from the previous job's, exactly as Hydra would compose them.

Hydra composes every job of a sweep from scratch: about 0.1 s a job, as long as a short
turn's simulation. A sweep's jobs mostly differ in a value or two, so the project's sweeper
(``hydra_plugins.frtv_dart.checked_sweeper``) hands its launcher a config loader that
composes a job with Hydra only when it must, and otherwise derives it from the last job
Hydra composed. Whatever launcher runs the jobs, in this process or in workers, gets it.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

from hydra._internal.config_loader_impl import get_overrides_dirname
from hydra.core.config_loader import ConfigLoader
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import OverrideType
from omegaconf import DictConfig, OmegaConf

_ABSENT = object()


def derive_sweep_config(template: DictConfig, template_overrides: Sequence[str],
                        overrides: Sequence[str]) -> DictConfig | None:
    """A job's config from another job's of the same sweep, as Hydra would compose it, when
    the two differ only in the plain values of the same settings; None otherwise (a config
    group, an addition or deletion, a structure, or a value Hydra would refuse)."""
    if len(overrides) != len(template_overrides):
        return None
    parser = OverridesParser.create()
    try:
        changes = []
        for before, after in zip(template_overrides, overrides):
            if before == after:
                continue
            old, new = parser.parse_override(before), parser.parse_override(after)
            key = new.key_or_group
            node = OmegaConf.select(template, key, default=_ABSENT,
                                    throw_on_resolution_failure=False)
            if (key != old.key_or_group or new.type != OverrideType.CHANGE
                    or new.package is not None or new.is_hydra_override()
                    or isinstance(new.value(), (dict, list)) or node is _ABSENT
                    or OmegaConf.is_config(node)):
                return None  # a config group, an addition or deletion, a structure: Hydra's
            changes.append(new)
        derived = copy.deepcopy(template)
        for override in changes:
            OmegaConf.update(derived, override.key_or_group, override.value(), merge=True)
    except Exception:  # a value Hydra would refuse: let Hydra compose it and say so
        return None
    job = derived.hydra.job.config.override_dirname
    parsed = parser.parse_overrides(list(overrides))
    derived.hydra.overrides.task = list(overrides)
    derived.hydra.job.override_dirname = get_overrides_dirname(
        overrides=parsed, exclude_keys=list(job.exclude_keys), item_sep=job.item_sep,
        kv_sep=job.kv_sep)
    return derived


class DerivingConfigLoader(ConfigLoader):
    """Hydra's config loader, deriving a sweep job's config when it can (see the module)."""

    def __init__(self, inner: ConfigLoader) -> None:
        self.inner = inner
        # The master config, overrides and pristine config of the last job Hydra composed.
        self._template: tuple[DictConfig, list[str], DictConfig] | None = None

    def load_sweep_config(self, master_config: DictConfig,
                          sweep_overrides: list[str]) -> DictConfig:
        derived = None
        if self._template is not None and self._template[0] is master_config:
            derived = derive_sweep_config(self._template[2], self._template[1], sweep_overrides)
        if derived is None:
            config = self.inner.load_sweep_config(master_config, sweep_overrides)
            self._template = (master_config, list(sweep_overrides), copy.deepcopy(config))
            return config
        # As Hydra's load_sweep_config does, for values resolved once per sweep (timestamps).
        OmegaConf.copy_cache(from_config=master_config, to_config=derived)
        return derived

    def load_configuration(self, *args, **kwargs):
        return self.inner.load_configuration(*args, **kwargs)

    def get_search_path(self):
        return self.inner.get_search_path()

    def get_sources(self):
        return self.inner.get_sources()

    def list_groups(self, parent_name):
        return self.inner.list_groups(parent_name)

    def get_group_options(self, *args, **kwargs):
        return self.inner.get_group_options(*args, **kwargs)

    def compute_defaults_list(self, *args, **kwargs):
        return self.inner.compute_defaults_list(*args, **kwargs)
