"""The finder model an inspection uses: given, bundled, cached, or built on demand
(docs/inspect.md, "Many passes: the command").

In this order: the model of ``--model``; the bundled model where the scenario's key is its own
(finder_model.scenario_key: train, track, bridge, contact model, solver); a bundled or cached
model made for the scenario's key (model/store.py: the cache is ``$TTBI_FINDER_MODELS``, default
``~/.cache/ttbi/finder_models``); with ``build``, a model built now for the scenario's train and
bridge (offline/build_model.build on a local Dask cluster) and kept in the cache; else the
bundled model's refusal (FinderModelMismatch: exit 2, naming the parts that differ).
"""

from __future__ import annotations

import time

from .estimator import twin_runs
from .model.finder_model import FinderModel, FinderModelMismatch, default_model, describe_scenario, load_model
from .model.store import cache_dir, find_model, save_in_cache

BUILD_HINT = ("or pass --build-model to build it now (offline/build_model.py on a local Dask cluster: about 6 "
              "minutes on two workers for the one-car train) and keep it in the cache, {cache}")


def finder_model_for(base: dict | None, model_path: str | None = None, build: bool = False,
                     workers: int | None = None, say=None) -> FinderModel:
    """The model for a pass of scenario ``base`` (module doc); ``say(text)`` tells on stderr which
    model was taken from the cache or built."""
    say = say or (lambda text: None)
    if model_path:
        return load_model(model_path)
    bundled = default_model()
    if base is None:
        return bundled
    try:
        bundled.check(base)
        return bundled
    except FinderModelMismatch:
        model, path = find_model(base)
        if model is not None:
            say(f"finder model for {describe_scenario(base)}: {path} ({model.made_for})")
            return model
        if not build:
            raise
    return build_and_cache(base, workers, say)


def build_and_cache(base: dict, workers: int | None, say) -> FinderModel:
    """A model built for ``base``'s train and bridge (on its smooth rail) on a local Dask cluster of
    ``workers`` processes (default: the CPUs), kept in the cache; progress through ``say``."""
    from ttbi_studies.execute import dask_client

    from .offline.build_model import build

    scenario = twin_runs.variant(base, rssi=[], random_profile=None)
    say(f"no finder model for {describe_scenario(scenario)}: building one (--build-model) ...")
    t0 = time.perf_counter()
    with dask_client(None, workers) as client:
        model = build(scenario, client, default_model(), progress=lambda text: say(f"build_model: {text}"))
    path = save_in_cache(model)
    say(f"built a finder model for {model.made_for} in {time.perf_counter() - t0:.0f} s; cached at {path}")
    return model


def build_hint() -> str:
    """What to add to the bundled model's refusal: the --build-model way out and the cache."""
    return BUILD_HINT.format(cache=cache_dir())
