"""The ``--policies``, ``--param`` and ``--jobs`` arguments of the experiment commands."""

from __future__ import annotations

from cease_model.policies import POLICY_NAMES


def jobs(n: int) -> int:
    """``--jobs``: the number of parallel processes, 1 to 64."""
    if not 1 <= n <= 64:
        raise ValueError(f"--jobs: must be in [1, 64], got {n}")
    return n


def policies(text: str, extra: tuple[str, ...] = ()) -> list[str]:
    """Comma-separated policy names, each one the scheduler knows (or one of the command's ``extra`` ones)."""
    names = [p.strip() for p in text.split(",") if p.strip()]
    known = (*POLICY_NAMES, *extra)
    bad = [p for p in names if p not in known]
    if bad or not names:
        raise ValueError(f"--policies: unknown {', '.join(bad) or '(none)'}; expected some of {', '.join(known)}")
    return names


def param_grid(specs: list[str], campaign: bool = False) -> list[dict[str, float]]:
    """The settings of ``--param`` specs; on a campaign also ``ssm.``, ``tracker.``, ``potentials.``, ``planner.``
    and ``watchdog.<field>``."""
    import itertools

    from cease_model.coos import CoosParams
    from cease_sim.campaign.runner import cell_overrides, scalar_cell_fields

    axes, cell = [], scalar_cell_fields()
    for spec in specs:
        name, _, values = spec.partition("=")
        if campaign and "." in name:
            cell_overrides({name: 1.0})  # raises for an unknown field
        elif name not in cell and name not in CoosParams.__dataclass_fields__:
            raise ValueError(f"--param: unknown parameter {name!r}")
        try:
            axes.append([(name, float(v)) for v in values.split(",")])
        except ValueError:
            raise ValueError(f"--param {name}: values must be numbers, got {values!r}") from None
    return [dict(combo) for combo in itertools.product(*axes)] if axes else [{}]
