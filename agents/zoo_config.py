"""RL Zoo hyperparameter files, read without running code from them.

RL Zoo's ``ExperimentManager`` runs a file's code in several ways: it
``exec``s a ``.py`` config, imports a config named as a module, ``eval``s
the string values of ``policy_kwargs``, ``normalize``,
``replay_buffer_class``, ``replay_buffer_kwargs`` and ``monitor_kwargs``,
and imports the classes that ``env_wrapper``, ``vec_env_wrapper`` and
``callback`` name. graspgym reads the YAML file itself (``yaml.safe_load``)
and gives RL Zoo those values already evaluated, so RL Zoo evaluates nothing
from the file:

* a string value of an evaluated key is read as the restricted Python of RL
  Zoo's own files (:func:`literal`: numbers, strings, booleans, ``None``,
  lists, tuples, dicts, ``dict(key=value, ...)`` and ``nn.<Name>``, a class
  of ``torch.nn``); any other expression is refused;
* a wrapper or a callback, and any file but ``.yml`` / ``.yaml``, is refused.

``trust_config=True`` (``--trust-config``) hands RL Zoo the file as it is,
for configs whose code you trust.
"""

from __future__ import annotations

import ast
from pathlib import Path

import yaml

__all__ = ["EVALUATED", "IMPORTED", "literal", "check_conf_suffix", "zoo_overrides"]

EVALUATED = ("policy_kwargs", "normalize", "replay_buffer_class", "replay_buffer_kwargs", "monitor_kwargs")
"""the keys whose string values RL Zoo evaluates as Python"""
IMPORTED = ("env_wrapper", "vec_env_wrapper", "callback")
"""the keys that name classes RL Zoo imports"""
TRUST_HINT = "pass --trust-config (trust_config=True) to let RL Zoo run it"


def literal(text: str):
    """The value of ``text`` in RL Zoo's restricted Python (module docstring);
    ``ValueError`` for anything else (calls other than ``dict``, names other
    than ``nn.<Name>``, operators)."""
    try:
        tree = ast.parse(text.strip(), mode="eval").body
    except SyntaxError:
        raise ValueError(f"not Python: {text!r}") from None
    return _value(tree, text)


def _value(node, text: str):  # noqa: C901 - one case per node kind
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        operand = _value(node.operand, text)
        if isinstance(operand, (int, float)) and not isinstance(operand, bool):
            return -operand
    if isinstance(node, ast.List):
        return [_value(e, text) for e in node.elts]
    if isinstance(node, ast.Tuple):
        return tuple(_value(e, text) for e in node.elts)
    if isinstance(node, ast.Dict) and None not in node.keys:
        return {_value(k, text): _value(v, text) for k, v in zip(node.keys, node.values)}
    if (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id == "dict"
        and not node.args
        and all(k.arg is not None for k in node.keywords)
    ):
        return {k.arg: _value(k.value, text) for k in node.keywords}
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "nn":
        from torch import nn

        value = getattr(nn, node.attr, None)
        if isinstance(value, type):
            return value
    raise ValueError(f"{ast.unparse(node)!r} in {text!r} is code, not a value")


def check_conf_suffix(path: Path) -> Path:
    """``path`` if it is a YAML file (RL Zoo runs ``.py`` configs and module names)."""
    if path.suffix not in (".yml", ".yaml"):
        what = f"an RL Zoo config file must be YAML (.yml or .yaml), got {str(path)!r}"
        raise ValueError(f"{what}; {TRUST_HINT}")
    return path


def zoo_overrides(path, env_id: str, trust_config: bool = False) -> dict:
    """The values of ``env_id``'s entry in the RL Zoo file ``path`` that RL Zoo
    would evaluate, evaluated by :func:`literal`, to hand it as overrides (so it
    evaluates nothing); ``{}`` with ``trust_config``. ``ValueError`` names the
    key and the file of what only running code could read."""
    path = Path(path)
    if trust_config:
        return {}
    check_conf_suffix(path)
    entry = (yaml.safe_load(path.read_text()) or {}).get(env_id) or {}
    for key in IMPORTED:
        if entry.get(key) is not None:
            what = f"names code for RL Zoo to import ({entry[key]!r})"
            raise ValueError(f"{key} in {path} {what}; {TRUST_HINT}")
    out = {}
    for key in EVALUATED:
        if isinstance(entry.get(key), str):
            try:
                out[key] = literal(entry[key])
            except ValueError as exc:
                raise ValueError(f"{key} in {path}: {exc}; {TRUST_HINT}") from None
    return out
