"""A per-process cache of artificial-joint-limit certificates.

A campaign runs many ``ft-limits`` cells from the same start (one seed, no start noise, or
the same seed's noise): their certificates are identical, because
:func:`~ftcontrol.sim.ft_limits.certify_limits` is deterministic in its inputs (arm, path,
start, search settings; its draws are seeded). The cache key holds all of them: the model
file (path, size, modification time), the scenario's ``[model]`` and ``[path]`` sections,
the start configuration's bytes and the start target, and the search settings. A hit
returns the same frozen :class:`~ftcontrol.sim.ft_limits.FTCertificate`; results are the
same as without the cache.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.memo import LRUCache, file_stamp
from ftcontrol.sim.ft_limits import FT_SEARCH, FTCertificate, certify_limits
from ftcontrol.sim.scenario import Scenario
from ftcontrol.sim.trajectories import Path as TargetPath

__all__ = ["CACHE_SIZE", "cached_certificate"]

CACHE_SIZE = 32
"""Certificates kept per process (least recently used dropped first)."""

_CACHE: LRUCache[tuple[Any, ...], FTCertificate] = LRUCache(CACHE_SIZE)


def _key(sc: Scenario, path: TargetPath, q0: NDArray[np.float64]) -> tuple[Any, ...]:
    start = path.sample(0.0).position
    return (*file_stamp(sc.model_path), sc.model.model_dump_json(), sc.path.model_dump_json(),
            np.asarray(q0, dtype=np.float64).tobytes(), np.asarray(start, dtype=np.float64).tobytes(),
            json.dumps(FT_SEARCH, sort_keys=True))


def cached_certificate(sc: Scenario, kin: ArmKinematics, path: TargetPath, q0: NDArray[np.float64]) -> FTCertificate:
    """The certificate of ``path`` from ``q0`` with the simulation's settings
    (:data:`~ftcontrol.sim.ft_limits.FT_SEARCH`), computed once per key in this process."""
    return _CACHE.get_or_make(_key(sc, path, q0), lambda: certify_limits(kin, path, q0, **FT_SEARCH))
