"""The ``--policies`` argument of the experiment commands."""

from __future__ import annotations

from cease_model.policies import POLICY_NAMES


def policies(text: str, extra: tuple[str, ...] = ()) -> list[str]:
    """Comma-separated policy names, each one the scheduler knows (or one of the command's ``extra`` ones)."""
    names = [p.strip() for p in text.split(",") if p.strip()]
    known = (*POLICY_NAMES, *extra)
    bad = [p for p in names if p not in known]
    if bad or not names:
        raise ValueError(f"--policies: unknown {', '.join(bad) or '(none)'}; expected some of {', '.join(known)}")
    return names
