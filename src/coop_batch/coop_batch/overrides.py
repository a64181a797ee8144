"""Scenario overrides from the command line (`--set KEY=JSON`) and from sweep specs: every key checked against the
Scenario's fields, the law's gains and the plant's parameters; a bad one is refused (BadInput) naming the valid ones."""
from __future__ import annotations

import json
from dataclasses import fields

from coop_annr_controller.factory import check_retune, gain_specs
from coop_common.spec import ParameterError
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


def parse_set_at(sc: Scenario, items):
    """--set-at STEP:gains.NAME=JSON (every arm) or STEP:armN.gains.NAME=JSON (arm N): a run-time gain change
    applied at state STEP, as a running controller applies a SetParameters call (Scenario.set_at). Only the gains
    that may change while running are accepted (factory.check_retune)."""
    out = list(sc.set_at)
    for item in items or []:
        step, colon, rest = item.partition(":")
        key, eq, val = rest.partition("=")
        arm, dot, name = key.partition(".gains.") if key.startswith("arm") else ("", "", key.removeprefix("gains."))
        if not (colon and eq and step.isdigit() and (key.startswith("gains.") or (dot and arm[3:].isdigit()))):
            raise BadInput(f"--set-at '{item}': expected STEP:gains.NAME=JSON or STEP:armN.gains.NAME=JSON, e.g. "
                           "500:gains.kappa=0.1")
        try:
            value = json.loads(val)
            changes = check_retune(sc.law, sc.variant, {name: value})
        except json.JSONDecodeError:
            raise BadInput(f"--set-at {key}: '{val}' is not JSON") from None
        except ParameterError as exc:
            raise BadInput(f"--set-at {item}: {exc}") from None
        out.append((int(step), int(arm[3:]) if arm else 0, changes))
    sc.set_at = tuple(out)
    return sc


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
