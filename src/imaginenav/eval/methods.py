"""The paper's methods by name: table 1's baselines and table 2's ablations.

Each method is plain data (a JSON-able dict): ``agent`` (``imaginenav`` | ``fbe`` | ``random``)
and, for ImagineNav variants, the component names. ``*-vlm`` variants use the ``vlm`` planner and
are only offered when a VLM endpoint is configured.

Table 2 of the paper (Imagination / Where2Imagine / NVS):

=====================  ===========  =============  ===========================
method                 imagination  where2imagine  views
=====================  ===========  =============  ===========================
``no-imagination``     no           no             current views, 2 m along
``uniform-oracle``     yes          no             true render at 2 m
``imaginenav-oracle``  yes          yes            true render (ImagineNav-Oracle)
``uniform-warp``       yes          no             synthesized (``warp``) at 2 m
``imaginenav``         yes          yes            synthesized (``warp``)
=====================  ===========  =============  ===========================
"""

from __future__ import annotations

from typing import Any

__all__ = ["BASE_METHODS", "TABLE2_METHODS", "TABLE1_METHODS", "resolve_methods"]

_IMAGINENAV = {"agent": "imaginenav", "planner": "semantic", "detector": "semantic", "controller": "geometric"}

BASE_METHODS: dict[str, dict[str, Any]] = {
    "random": {"agent": "random"},
    "fbe": {"agent": "fbe", "detector": "semantic"},
    "no-imagination": {**_IMAGINENAV, "proposer": "none", "synthesizer": "warp"},
    "uniform-oracle": {**_IMAGINENAV, "proposer": "uniform", "synthesizer": "oracle"},
    "imaginenav-oracle": {**_IMAGINENAV, "proposer": "where2imagine", "synthesizer": "oracle"},
    "uniform-warp": {**_IMAGINENAV, "proposer": "uniform", "synthesizer": "warp"},
    "imaginenav": {**_IMAGINENAV, "proposer": "where2imagine", "synthesizer": "warp"},
}
TABLE1_METHODS = ("random", "fbe", "imaginenav", "imaginenav-oracle")
TABLE2_METHODS = ("no-imagination", "uniform-oracle", "imaginenav-oracle", "uniform-warp", "imaginenav")


def resolve_methods(names: list[str], *, vlm: dict[str, Any] | None = None, overrides: dict[str, Any] | None = None) -> dict[str, dict[str, Any]]:
    """Method name -> its config. ``name-vlm`` is ``name`` with the VLM planner (needs ``vlm``)."""
    out: dict[str, dict[str, Any]] = {}
    for name in names:
        base_name, _, suffix = name.partition("-vlm") if name.endswith("-vlm") else (name, "", "")
        if base_name not in BASE_METHODS:
            raise KeyError(
                f"unknown method {name!r}; choose from: {', '.join(BASE_METHODS)} (and <name>-vlm for ImagineNav variants)"
            )
        method = dict(BASE_METHODS[base_name])
        if name.endswith("-vlm"):
            if method.get("agent") != "imaginenav":
                raise KeyError(f"method {name!r}: only ImagineNav variants have a VLM planner")
            if not vlm:
                raise ValueError(f"method {name!r} needs a VLM endpoint (--vlm-base-url / --vlm-model)")
            method["planner"] = "vlm"
            method["planner_options"] = dict(vlm)
        method.update(overrides or {})
        out[name] = method
    return out
