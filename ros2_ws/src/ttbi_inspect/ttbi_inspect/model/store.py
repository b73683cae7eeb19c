"""Where finder models are kept, and the one for a scenario.

A model is found by its scenario key (finder_model.scenario_key: the train, track, bridge,
contact model and solver it was made for): first among the models bundled with the package
(this folder's *.json: the bundled scenarios' decks with one and three cars), then in the cache
(``$TTBI_FINDER_MODELS``, default ``~/.cache/ttbi/finder_models``), where
ttbi_inspect.offline.build_model writes the ones it makes on demand, one file per key
(:func:`cache_path`).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from .finder_model import FinderModel, FinderModelError, load_model, scenario_key

BUNDLED_DIR = Path(__file__).resolve().parent
CACHE_ENV = "TTBI_FINDER_MODELS"


def cache_dir() -> Path:
    """The folder of the models made on demand (CACHE_ENV, default ~/.cache/ttbi/finder_models)."""
    return Path(os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "ttbi" / "finder_models")


def key_name(key: dict) -> str:
    """The file name of a model with scenario key ``key`` in the cache."""
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16] + ".json"


def cache_path(scenario: dict) -> Path:
    """Where the model made on demand for ``scenario`` is kept."""
    return cache_dir() / key_name(scenario_key(scenario))


def _candidates() -> list:
    bundled = sorted(BUNDLED_DIR.glob("*.json"))
    cached = sorted(cache_dir().glob("*.json")) if cache_dir().is_dir() else []
    return bundled + cached


def find_model(scenario: dict) -> tuple:
    """(model, path) of a bundled or cached model made for ``scenario``, or (None, None). A cached
    file that cannot be read as a model is passed over (a later build replaces it)."""
    key = scenario_key(scenario)
    for path in _candidates():
        try:
            with open(path) as f:
                data = json.load(f)
            if not isinstance(data, dict) or data.get("scenario_key") != key:
                continue
            return load_model(path), path
        except (OSError, ValueError, FinderModelError):
            continue
    return None, None


def save_in_cache(model: FinderModel) -> Path:
    """Keep a model made on demand in the cache; returns its path."""
    path = cache_dir() / key_name(model.scenario_key)
    path.parent.mkdir(parents=True, exist_ok=True)
    return model.save(path)
