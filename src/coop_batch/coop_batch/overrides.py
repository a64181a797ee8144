"""Scenario overrides from the command line (`--set KEY=JSON`) and from sweep specs: every key checked against the
Scenario's fields, the law's gains and the plant's parameters; a bad one is refused (BadInput) naming the valid ones."""
from __future__ import annotations

import json
from dataclasses import fields

from coop_annr_controller.factory import gain_specs
from coop_plant_sim.params import PlantParams

from .batch import Scenario


class BadInput(ValueError):
    """Bad command-line or spec input: one line, exit 2."""


def parse_sets(sc: Scenario, sets):
    """--set KEY=JSON overrides; an unknown key or a value that is not JSON is refused (BadInput), listing the
    valid keys. Gain and plant values are checked when the scenario is built (make_controller, PlantParams)."""
    values = {}
    for item in sets or []:
        key, eq, val = item.partition("=")
        if not eq:
            raise BadInput(f"--set '{item}': expected KEY=JSON, e.g. gains.kappa=0.1")
        try:
            values[key] = json.loads(val)
        except json.JSONDecodeError:
            raise BadInput(f"--set {key}: '{val}' is not JSON (strings need quotes: {key}='\"name\"')") from None
    return apply_overrides(sc, values, "--set ")


def apply_overrides(sc: Scenario, values: dict, where: str = ""):
    """Set Scenario fields, `gains.<name>`, `plant.<name>` and `believed_bases.<arm>` from `values`; an unknown key
    is refused (BadInput) with the list of valid ones (shared by --set and sweep specs)."""
    top = sorted(f.name for f in fields(Scenario) if f.name not in ("gains", "plant"))
    for key, v in values.items():          # the law and variant first: they decide which gains exist
        if key in ("law", "variant"):
            setattr(sc, key, v)
    gains = sorted(s.name for s in gain_specs(sc.law, sc.variant, prefix=""))
    plant = sorted(PlantParams().to_dict())
    for key, v in values.items():
        if key.startswith("gains."):
            if key[6:] not in gains:
                raise BadInput(f"{where}{key}: unknown {sc.law} gain; valid: {', '.join(gains)}")
            sc.gains[key[6:]] = v
        elif key.startswith("plant."):
            if key[6:].split(".")[0] not in plant:
                raise BadInput(f"{where}{key}: unknown plant parameter; valid: {', '.join(plant)}")
            sc.plant[key[6:]] = v
        elif key.startswith("believed_bases."):
            arm = key[len("believed_bases."):]
            if not arm.isdigit() or int(arm) < 1:
                raise BadInput(f"{where}{key}: expected believed_bases.<arm>, an arm id >= 1")
            sc.believed_bases = {**sc.believed_bases, int(arm): tuple(v)}
        elif key in top:
            setattr(sc, key, tuple(v) if isinstance(v, list) else v)
        else:
            raise BadInput(f"{where}{key}: unknown key; valid: {', '.join(top)}, gains.<name>, plant.<name>, "
                           "believed_bases.<arm>")
    return sc
